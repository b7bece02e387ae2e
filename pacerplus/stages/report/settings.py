"""Typed settings of the report stage: config section `report` (defaults == configs/default.yaml)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ReportSettings:
    """The `report` section."""

    video: bool = True  # render the side-by-side MP4 per pedestrian (camera | reference | simulation)
    panel_width: int = 240  # px, width of each of the video's three panels (even)
    panel_height: int = 320  # px, height of the video (even)
    max_video_seconds: float = 20.0  # render at most this many seconds of each pedestrian's scored frames
    camera_distance: float = 3.5  # m, MuJoCo camera distance from the pelvis (side view)
    crop_margin: float = 0.15  # camera crop: fraction of the keypoint box added on each side
    thumbnails: int = 6  # keypoint overlay thumbnails per pedestrian (evenly spaced)
    thumbnail_height: int = 140  # px, height of a thumbnail in the page
