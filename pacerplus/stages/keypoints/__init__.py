"""The keypoints stage: per pedestrian, 2D keypoints with per-joint confidence from an ONNX model.

Model adapters live in `adapters` (blazepose, heatmap, simcc), crops in `crops`, the mapping to
the 24-joint skeleton in `landmarks`, the stage itself in `stage`.
"""

from pacerplus.stages.keypoints.stage import run

PER_PEDESTRIAN = True

__all__ = ["PER_PEDESTRIAN", "run"]
