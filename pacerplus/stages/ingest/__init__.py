"""The ingest stage: a Waymo v2 segment -> frame index, calibrations, ego poses and pedestrian
tracks (docs/stages/ingest.md). One job per segment writes the tables and SEGMENT (last, the
Snakemake checkpoint); one light job per pedestrian checks its track and writes TRACK."""

from pacerplus.core.catalogue import (
    BOXES2D,
    CAMERAS,
    EGO_POSES,
    FRAMES,
    HKP_CAMERA,
    HKP_LIDAR,
    LIDAR,
    SEGMENT,
    TRACK,
    TRACKS,
)
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.ingest.settings import IngestSettings

STAGE = StageDeclaration(
    name="ingest",
    # per_pedestrian=False: the segment job writes everything but TRACK; the per-pedestrian check
    # job (the same run, given --pedestrian; workflow/rules/stages.smk, rule ingest_pedestrian) writes TRACK.
    per_pedestrian=False,
    settings=IngestSettings,
    reads=(),
    writes=(SEGMENT, FRAMES, EGO_POSES, TRACKS, BOXES2D, HKP_CAMERA, HKP_LIDAR, CAMERAS, LIDAR, TRACK),
    run="pacerplus.stages.ingest.stage:run",
    mem_mb=1000,
)
