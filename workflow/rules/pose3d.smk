# pose3d: per pedestrian, 3D joint rotations + world root = kinematic reference at 30 Hz.

if "pose3d" in AVAILABLE and wanted("pose3d"):

    rule pose3d:
        input:
            PEDESTRIAN_OUTPUT["keypoints"],
            SEGMENT_OUTPUT["terrain"],
        output:
            PEDESTRIAN_OUTPUT["pose3d"],
        params:
            settings=settings_hash("pose3d"),
        log:
            "logs/{segment}/pose3d/{pedestrian}.log",
        benchmark:
            "benchmarks/{segment}/pose3d/{pedestrian}.tsv",
        threads: threads_for("pose3d")
        resources:
            mem_mb=1500,
        shell:
            stage_cmd("pose3d", per_pedestrian=True)
