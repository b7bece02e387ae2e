"""Keypoints for person boxes in images: crop, run the model, map back, map to 24 joints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.stages.keypoints.adapters import KeypointModel, load_model
from pacerplus.stages.keypoints.crops import Crop, crop_for_box, extract
from pacerplus.stages.keypoints.landmarks import JointMapping, joint_mapping
from pacerplus.stages.keypoints.settings import KeypointsSettings


@dataclass(frozen=True)
class Keypoints:
    """Results for N boxes, in image pixels."""

    uv: np.ndarray  # [N, 24, 2]
    conf: np.ndarray  # [N, 24]
    landmarks_uv: np.ndarray  # [N, L, 2]
    landmarks_conf: np.ndarray  # [N, L]
    landmarks3d: np.ndarray | None  # [N, L, 3] model frame (m) or None
    joints3d: np.ndarray | None  # [N, 24, 3] the 24 joints from landmarks3d, or None
    crops: list[Crop]


class KeypointEstimator:
    """A loaded model plus its joint mapping: boxes in images -> keypoints."""

    def __init__(self, model: KeypointModel, batch_size: int = 8) -> None:
        self.model = model
        self.mapping: JointMapping = joint_mapping(model.landmark_names)
        self.batch_size = batch_size

    @classmethod
    def from_settings(cls, s: KeypointsSettings, threads: int) -> "KeypointEstimator":
        """The estimator of the `keypoints` settings; `threads` = job_threads(config, "keypoints")."""
        return cls(load_model(s.model, threads=threads), batch_size=s.batch_size)

    def crop(self, image: np.ndarray, box: np.ndarray, margin: float) -> tuple[Crop, np.ndarray]:
        c = crop_for_box(box, self.model.input_size, margin)
        return c, extract(image, c)

    def run_crops(self, crops: list[Crop], pixels: np.ndarray) -> Keypoints:
        """Model results for prepared crops (pixels [N, H, W, 3] uint8) mapped back to the image."""
        out = self.model.infer(pixels, batch_size=self.batch_size)
        lm_uv = np.stack([c.to_image(uv) for c, uv in zip(crops, out.uv)]) if crops else out.uv
        joints3d = self.mapping.positions(out.xyz) if out.xyz is not None else None
        return Keypoints(
            uv=self.mapping.positions(lm_uv),
            conf=self.mapping.confidences(out.conf),
            landmarks_uv=lm_uv,
            landmarks_conf=out.conf,
            landmarks3d=out.xyz,
            joints3d=joints3d,
            crops=list(crops),
        )

    def predict(self, image: np.ndarray, boxes: np.ndarray, margin: float) -> Keypoints:
        """Keypoints for boxes [N, 4] (x0, y0, x1, y1) in one RGB image [H, W, 3] uint8."""
        crops, pixels = [], []
        for box in np.atleast_2d(boxes):
            c, px = self.crop(image, box, margin)
            crops.append(c)
            pixels.append(px)
        w, h = self.model.input_size
        stack = np.stack(pixels) if pixels else np.zeros((0, h, w, 3), np.uint8)
        return self.run_crops(crops, stack)
