# keypoints: per pedestrian, 2D keypoints + confidence from the camera frames.

if "keypoints" in AVAILABLE and wanted("keypoints"):

    rule keypoints:
        input:
            PEDESTRIAN_OUTPUT["ingest"],
            "{segment}/ingest/segment.json",
            lambda w: log_files(w.segment, ["camera_image"]),
        output:
            PEDESTRIAN_OUTPUT["keypoints"],
        params:
            settings=settings_hash("keypoints"),
        log:
            "logs/{segment}/keypoints/{pedestrian}.log",
        benchmark:
            "benchmarks/{segment}/keypoints/{pedestrian}.tsv",
        threads: threads_for("keypoints")
        resources:
            mem_mb=1500,
        shell:
            stage_cmd("keypoints", per_pedestrian=True)
