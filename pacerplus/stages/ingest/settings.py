"""Typed settings of the ingest stage: the `ingest` section of the config."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pacerplus.io.waymo.plausibility import BoxLimits


@dataclass(frozen=True)
class IngestSettings:
    """The `ingest` section (configs/default.yaml; docs/stages/ingest.md)."""

    min_track_frames: int = 5  # pedestrians seen in fewer log frames are dropped
    origin_shift: str = "none"  # none | first_pose: subtracted from every world position
    boxes2d: str = "auto"  # auto | camera_box | projected | none
    min_box2d_px: float = 4.0  # projected 2D boxes narrower or shorter than this (px) are dropped
    count_lidar_points: bool = True  # decode every range image to count points for lidar.json
    max_box_size: float = 3.0  # m: a box side longer than this is implausible (dropped, counted)
    max_box_range: float = 150.0  # m: ... a box centre farther than this (xy) from the vehicle
    max_box_speed: float = 12.0  # m/s: ... a box reached faster than this from its neighbours

    @property
    def box_limits(self) -> "BoxLimits":
        from pacerplus.io.waymo.plausibility import BoxLimits

        return BoxLimits(self.max_box_size, self.max_box_range, self.max_box_speed)
