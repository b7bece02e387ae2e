"""The terrain stage: LiDAR returns around the pedestrians' paths -> ground -> the height grid the
simulator stands on, one job per segment (docs/stages/terrain.md)."""

from pacerplus.core.catalogue import (EGO_POSES, HEIGHT_PNG, HEIGHTGRID, PEDESTRIAN_POINTS, SEGMENT, TERRAIN_JSON,
                                      TERRAIN_PLY, TRACKS)
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.terrain.settings import TerrainSettings

STAGE = StageDeclaration(
    name="terrain",
    per_pedestrian=False,
    settings=TerrainSettings,
    reads=(SEGMENT, TRACKS, EGO_POSES),
    writes=(HEIGHTGRID, TERRAIN_JSON, TERRAIN_PLY, HEIGHT_PNG, PEDESTRIAN_POINTS),
    run="pacerplus.stages.terrain.stage:run",
    mem_mb=2000,
)
