# Snakemake profile: run every job on this machine (`pacerplus run ... --profile local`, the default).
# Keys are Snakemake command-line options; `pacerplus run` adds --cores, --keep-going and
# --rerun-incomplete itself.
executor: local
latency-wait: 5
printshellcmds: false
# Memory and threads per job come from the stage declarations (STAGE in pacerplus/stages/<stage>/__init__.py).
