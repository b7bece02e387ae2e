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
    target: str = "blazepose"  # the IK's 3D target: the keypoint model's joints3d | lifter (the 2D -> 3D lifter)
    lifter: str = "models/lifter/lifter.onnx"  # the lifter's .onnx (target: lifter); relative = shipped
    views: str = "best"  # best: the best camera's keypoints per frame | all: every view keypoints.cameras=all gives
    lidar: float = 0.0  # weight of the LiDAR term pulling the returns on the pedestrian onto the body (0 = off)
    lidar_scale: float = 0.04  # m: robust (Geman-McClure) scale of the point-to-surface distance
    lidar_max_points: int = 64  # returns per frame used by the fit (evenly subsampled)
    body_scale: bool = False  # scale the skeleton to the pedestrian's height from its 3D boxes (joint_pos, meta)
    root_xy: str = "box"  # root xy: the 3D box centre (box) or box centre + the fitted pelvis offset (fit)
    root_z: str = "ground"  # root height: lowest foot on the ground (ground) | box centre + fitted offset (fit)
    foot_prior: float = 0.0  # pull of the ankle and toe rotations towards a flat foot in the IK fit (0 = off)
    box: float = 0.0  # with the LiDAR term: weight pulling the posed body's tight box onto the 3D box (0 = off)
    lidar_confidence: float = 0.0  # confidence given to a joint the LiDAR supports (0 = rule off)
    lidar_confidence_points: int = 3  # ... returns it needs on the shapes meeting at the joint
    lidar_confidence_distance: float = 0.05  # ... within this distance (m) of their surface
    hmr: HMRSettings = field(default_factory=HMRSettings)

    def lifter_path(self) -> Path:
        return resolve_shipped(self.lifter)
