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
# Memory per job: the stage declarations' mem_mb (STAGE in pacerplus/stages/<stage>/__init__.py).
default-resources:
  runtime: 20            # minutes
set-resources:           # wall time (minutes) per rule
  ingest:
    runtime: 15
  ingest_pedestrian:
    runtime: 5
  terrain:
    runtime: 30
  keypoints:
    runtime: 30
  pose3d:
    runtime: 30
  masks:
    runtime: 5
  simulate:
    runtime: 120
  evaluate:
    runtime: 15
  report:
    runtime: 30
