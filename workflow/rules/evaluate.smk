# evaluate: per segment, metrics tables over every (non-failed) pedestrian.

if "evaluate" in AVAILABLE and wanted("evaluate"):

    rule evaluate:
        input:
            "{segment}/ingest/segment.json",
            SEGMENT_OUTPUT["terrain"],
            per_pedestrian(PEDESTRIAN_OUTPUT["pose3d"][0]),
            per_pedestrian(PEDESTRIAN_OUTPUT["masks"][0]),
            *[per_pedestrian(p) for p in PEDESTRIAN_OUTPUT["simulate"]],
        output:
            SEGMENT_OUTPUT["evaluate"],
            "{segment}/evaluate/table.md",
        params:
            settings=settings_hash("evaluate"),
        log:
            "logs/{segment}/evaluate.log",
        benchmark:
            "benchmarks/{segment}/evaluate.tsv",
        threads: 1
        resources:
            mem_mb=1500,
        shell:
            stage_cmd("evaluate")
