# simulate: per pedestrian, the humanoid on the terrain tracks the masked reference (all variants).

if "simulate" in AVAILABLE and wanted("simulate"):

    rule simulate:
        input:
            PEDESTRIAN_OUTPUT["pose3d"],
            PEDESTRIAN_OUTPUT["masks"],
            SEGMENT_OUTPUT["terrain"],
        output:
            PEDESTRIAN_OUTPUT["simulate"],
        params:
            settings=settings_hash("simulate"),
        log:
            "logs/{segment}/simulate/{pedestrian}.log",
        benchmark:
            "benchmarks/{segment}/simulate/{pedestrian}.tsv",
        threads: threads_for("simulate")
        resources:
            mem_mb=2000,
        shell:
            stage_cmd("simulate", per_pedestrian=True)
