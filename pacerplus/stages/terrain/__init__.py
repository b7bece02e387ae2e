"""The `terrain` stage: LiDAR returns -> ground -> HeightGrid for the simulator (docs/stages/terrain.md)."""

from pacerplus.stages.terrain.stage import run

PER_PEDESTRIAN = False

__all__ = ["PER_PEDESTRIAN", "run"]
