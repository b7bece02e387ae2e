# masks: per pedestrian, the [T, 24] trust mask from the reference's confidences.

if "masks" in AVAILABLE and wanted("masks"):

    rule masks:
        input:
            PEDESTRIAN_OUTPUT["pose3d"],
        output:
            PEDESTRIAN_OUTPUT["masks"],
        params:
            settings=settings_hash("masks"),
        log:
            "logs/{segment}/masks/{pedestrian}.log",
        benchmark:
            "benchmarks/{segment}/masks/{pedestrian}.tsv",
        threads: 1
        resources:
            mem_mb=500,
        shell:
            stage_cmd("masks", per_pedestrian=True)
