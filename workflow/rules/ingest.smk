# ingest: one job per segment (a checkpoint: its segment.json lists the pedestrians), then one
# light job per pedestrian that checks its track (so a bad pedestrian fails alone).

INGEST_ARTEFACTS = ["frames.parquet", "ego_poses.parquet", "tracks.parquet", "boxes2d.parquet",
                    "hkp_camera.parquet", "hkp_lidar.parquet", "cameras.json", "lidar.json"]


checkpoint ingest:
    input:
        lambda w: log_files(w.segment, [f for f in COMPONENTS if f not in ("camera_image", "lidar", "lidar_pose")]),
    output:
        segment="{segment}/ingest/segment.json",
        tables=[f"{{segment}}/ingest/{name}" for name in INGEST_ARTEFACTS],
    params:
        settings=settings_hash("ingest"),
    log:
        "logs/{segment}/ingest.log",
    benchmark:
        "benchmarks/{segment}/ingest.tsv",
    threads: 1
    resources:
        mem_mb=1000,
    shell:
        stage_cmd("ingest")


rule ingest_pedestrian:
    input:
        "{segment}/ingest/segment.json",
    output:
        "{segment}/ingest/{pedestrian}/track.json",
    params:
        settings=settings_hash("ingest"),
    log:
        "logs/{segment}/ingest/{pedestrian}.log",
    benchmark:
        "benchmarks/{segment}/ingest/{pedestrian}.tsv",
    threads: 1
    resources:
        mem_mb=300,
    shell:
        stage_cmd("ingest", per_pedestrian=True)
