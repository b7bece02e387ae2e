"""Typed settings of the pose3d stage: the `pose3d` section of the config."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from pacerplus.core.paths import resolve_shipped


@dataclass(frozen=True)
class HMRSettings:
    """`pose3d.hmr`: an optional human mesh recovery ONNX model with SMPL pose output."""

    path: str = ""  # .onnx file; "" = off (fit the keypoint model's 3D joints instead)
    sha256: str = ""  # checked at load ("" = skip)
    input_size: tuple[int, int] = (224, 224)  # model input (width, height), NCHW
    mean: tuple[float, float, float] = (123.675, 116.28, 103.53)  # input = (RGB - mean) / std, 0..255 scale
    std: tuple[float, float, float] = (58.395, 57.12, 57.375)
    margin: float = 0.2  # crop margin around the person box (fraction per side)

    @property
    def enabled(self) -> bool:
        return bool(self.path)

    def resolved_path(self) -> Path:
        return resolve_shipped(self.path)


@dataclass(frozen=True)
class Pose3DSettings:
    """The `pose3d` section (configs/default.yaml; docs/stages/pose3d.md)."""

    smoothing: float = 1.0  # weight of the robust penalty on joint accelerations in the IK fit (0 = none)
    iterations: int = 300  # Adam iterations of the whole-clip IK fit
    min_confidence: float = 0.05  # joints below this keypoint confidence are left out of the IK data term
    reprojection: float = 1.0  # weight of the 2D reprojection term of the IK (0 = 3D only)
    heading: str = "box"  # root heading from the 3D box track (box) or the fitted keypoints (keypoints)
    threads: int = 1  # torch threads for the IK fit (0 = run.threads)
    hmr: HMRSettings = field(default_factory=HMRSettings)
