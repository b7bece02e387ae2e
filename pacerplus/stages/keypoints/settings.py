"""Typed settings of the keypoints stage: the `keypoints` section of the config."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pacerplus.core.paths import resolve_shipped


@dataclass(frozen=True)
class ModelSettings:
    """`keypoints.model`: the 2D keypoint model (docs/stages/keypoints.md: how to plug another)."""

    kind: str = "blazepose"  # adapter: blazepose | heatmap (ViTPose/HRNet COCO-17) | simcc (RTMPose)
    path: str = "models/blazepose_full.onnx"  # .onnx file: absolute, or relative to the shipped files (pacerplus/)
    sha256: str = "1341aaf00e179210787e86d3e5d272d6b9e02820baa6de93522b46170e212b25"  # checked at load ("" = skip)
    input_size: tuple[int, int] = (256, 256)  # model input (width, height) px; checked against the file
    landmarks: str = "blazepose33"  # the model's landmark set: blazepose33 | coco17
    mean: tuple[float, float, float] = (123.675, 116.28, 103.53)  # heatmap/simcc input (RGB - mean) / std, 0..255
    std: tuple[float, float, float] = (58.395, 57.12, 57.375)  # blazepose ignores mean/std (RGB / 255)

    def resolved_path(self) -> Path:
        return resolve_shipped(self.path)


@dataclass(frozen=True)
class KeypointsSettings:
    """The `keypoints` section (configs/default.yaml; docs/stages/keypoints.md)."""

    model: ModelSettings = field(default_factory=ModelSettings)
    threads: int = 0  # onnxruntime intra-op threads (0 = run.threads)
    batch_size: int = 8  # crops per onnxruntime call (models with a dynamic batch dimension)
    margin: float = 0.25  # crop margin: fraction of the box size added on every side
    min_box_height: float = 24.0  # frames whose person box is shorter than this (px) are skipped
    overlays: int = 4  # overlay PNGs per pedestrian (evenly spaced frames)
    left_right: str = "box_heading"  # box_heading: fix left/right swaps from the 3D box heading | none
    min_good_share: float = 0.5  # the pedestrian fails when fewer of its frames with a box have a good image
    cameras: str = "best"  # best: the best-seen camera per frame | all: also every other usable camera (view_* arrays)
    min_view_share: float = 0.5  # cameras=all: a non-best view needs this share of its box inside the image
