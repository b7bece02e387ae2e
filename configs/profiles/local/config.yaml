# Snakemake profile: run every job on this machine (`pacerplus run ... --profile local`, the default).
# Keys are Snakemake command-line options; `pacerplus run` adds --cores, --keep-going and
# --rerun-incomplete itself.
executor: local
latency-wait: 5
printshellcmds: false
# Memory per job (MB); jobs wait until `resources: mem_mb` fits (unset = no limit on this machine).
default-resources:
  mem_mb: 1000
set-resources:
  ingest:
    mem_mb: 1000
  terrain:
    mem_mb: 2000
  keypoints:
    mem_mb: 1500
  simulate:
    mem_mb: 2000
  report:
    mem_mb: 2000
