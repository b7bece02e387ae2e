# report: per segment, the HTML page with tables, plots, overlays and videos.

if "report" in AVAILABLE and wanted("report"):

    rule report:
        input:
            SEGMENT_OUTPUT["evaluate"],
            "{segment}/evaluate/table.md",
            per_pedestrian(PEDESTRIAN_OUTPUT["keypoints"][0]),
        output:
            SEGMENT_OUTPUT["report"],
        params:
            settings=settings_hash("report"),
        log:
            "logs/{segment}/report.log",
        benchmark:
            "benchmarks/{segment}/report.tsv",
        threads: 1
        resources:
            mem_mb=2000,
        shell:
            stage_cmd("report")
