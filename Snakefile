# pacerplus workflow: ingest -> terrain -> keypoints -> pose3d -> masks -> simulate -> evaluate -> report.
#
# Run it through `pacerplus run LOG --out RUN` (pacerplus/pipeline/snakemake_driver.py), which calls
#   snakemake --snakefile Snakefile --directory RUN --config log=LOG run=RUN [config_file=F]
#             [until=STAGE] [pedestrians=ID,...] [exclude=SEG:ID,...] python=PYTHON
# Every rule runs `pacerplus stage NAME --log LOG --run RUN --segment SEG [--pedestrian ID] [--config F]`.
# Wildcards: segment (from the log's files), pedestrian (from the ingest checkpoint's segment.json).
# The rules are built from the stage declarations (workflow/rules/stages.smk).
# Outputs are paths relative to RUN (the working directory); logs go to RUN/logs/, per-job wall time
# and peak memory (Snakemake benchmark files) to RUN/benchmarks/.

include: "workflow/rules/common.smk"
include: "workflow/rules/stages.smk"


rule all:
    default_target: True
    input:
        final_targets,
