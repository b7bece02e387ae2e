# Snakemake profile for a SLURM cluster: every job is an sbatch job
# (`pacerplus run LOG --out RUN --profile slurm`).
# Needs: `pip install snakemake-executor-plugin-slurm` (the `cluster` extra of pyproject.toml), a
# shared filesystem holding the project's venv, the log and RUN at the same paths on every node.
# Set your account and partition below (or with --default-resources on the command line).
executor: slurm
jobs: 100                # jobs queued at once (a segment or a pedestrian is a job)
latency-wait: 60         # seconds to wait for outputs to appear on the shared filesystem
max-jobs-per-second: 5
default-resources:
  slurm_account: "CHANGE_ME"
  slurm_partition: "CHANGE_ME"
  runtime: 20            # minutes
  mem_mb: 1000
  cpus_per_task: 1
set-threads:
  keypoints: 2
  pose3d: 2
  simulate: 4
set-resources:
  ingest:
    mem_mb: 2000
    runtime: 15
  ingest_pedestrian:
    mem_mb: 500
    runtime: 5
  terrain:
    mem_mb: 4000
    runtime: 30
  keypoints:
    mem_mb: 3000
    runtime: 30
    cpus_per_task: 2
  pose3d:
    mem_mb: 3000
    runtime: 30
    cpus_per_task: 2
  masks:
    mem_mb: 500
    runtime: 5
  simulate:
    mem_mb: 4000
    runtime: 120
    cpus_per_task: 4
  evaluate:
    mem_mb: 2000
    runtime: 15
  report:
    mem_mb: 4000
    runtime: 30
