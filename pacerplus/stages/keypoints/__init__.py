"""The keypoints stage: per pedestrian, 2D keypoints with per-joint confidence from an ONNX model
(docs/stages/keypoints.md). Model adapters live in `adapters` (blazepose, heatmap, simcc), crops
in `crops`, the mapping to the 24-joint skeleton in `landmarks`, the stage itself in `stage`."""

from pacerplus.core.catalogue import BOXES2D, CAMERAS, EGO_POSES, KEYPOINT_OVERLAY, KEYPOINTS, TRACK, TRACKS
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.keypoints.settings import KeypointsSettings

STAGE = StageDeclaration(
    name="keypoints",
    per_pedestrian=True,
    settings=KeypointsSettings,
    reads=(TRACK, TRACKS, BOXES2D, CAMERAS, EGO_POSES),
    writes=(KEYPOINTS, KEYPOINT_OVERLAY),
    run="pacerplus.stages.keypoints.stage:run",
    mem_mb=1500,
    uses_threads=True,
)
