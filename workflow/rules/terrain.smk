# terrain: LiDAR points -> ground -> heightfield, one job per segment.

if "terrain" in AVAILABLE and wanted("terrain"):

    rule terrain:
        input:
            "{segment}/ingest/segment.json",
            lambda w: log_files(w.segment, ["lidar", "lidar_calibration", "lidar_pose", "vehicle_pose", "lidar_box"]),
        output:
            SEGMENT_OUTPUT["terrain"],
        params:
            settings=settings_hash("terrain"),
        log:
            "logs/{segment}/terrain.log",
        benchmark:
            "benchmarks/{segment}/terrain.tsv",
        threads: 1
        resources:
            mem_mb=2000,
        shell:
            stage_cmd("terrain")
