# Snakemake profile for a SLURM cluster: every job is an sbatch job
# (`pacerplus run LOG --out RUN --profile slurm`).
# Needs: `pip install snakemake-executor-plugin-slurm` (the `cluster` extra of pyproject.toml), a
# shared filesystem holding the project's venv, the log and RUN at the same paths on every node.
# Run for real on a one-node cluster (scripts/slurm_local.sh, tests/test_io_slurm.py; docs/waymo_io.md).
# Account and partition: left out, the plugin guesses the account from your past jobs (sacct) or
# submits without one, and sbatch takes the cluster's default partition. To set them, uncomment:
#   default-resources: add `slurm_account: "NAME"` and `slurm_partition: "NAME"`
# CPUs per job = the rule's threads, which come from the config (`run.threads`, or a stage's own
# `threads` knob, e.g. `simulate.threads`): raise them there, not here, so a job is given the CPUs
# its stage actually uses.
executor: slurm
jobs: 100                # jobs queued at once (a segment or a pedestrian is a job)
latency-wait: 60         # seconds to wait for outputs to appear on the shared filesystem
max-jobs-per-second: 5
# Job states from squeue: works with or without an accounting database (slurmdbd); the plugin itself
# switches to sacct when the cluster forgets finished jobs too soon (MinJobAge < 3 x the interval below).
slurm-status-command: squeue
slurm-init-seconds-before-status-checks: 15  # first status check after submitting (plugin default 40)
default-resources:
  runtime: 20            # minutes
  mem_mb: 1000
set-resources:           # memory (MB) and wall time (minutes) per rule; measured peaks are under 700 MB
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
  pose3d:
    mem_mb: 3000
    runtime: 30
  masks:
    mem_mb: 500
    runtime: 5
  simulate:
    mem_mb: 4000
    runtime: 120
  evaluate:
    mem_mb: 2000
    runtime: 15
  report:
    mem_mb: 4000
    runtime: 30
