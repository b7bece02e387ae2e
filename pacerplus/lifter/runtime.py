"""The shipped lifter at run time: onnxruntime only (no torch).

`Lifter(path)` loads the ONNX file (pacerplus/models/lifter/lifter.onnx by default) and checks its
metadata; `lift_keypoints(kp, intrinsics, lifter)` maps a keypoints.npz's arrays to per-frame
root-relative joint positions and joint rotations in each frame's model frame (`geometry`).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.errors import InputError
from pacerplus.core.onnx import custom_metadata, open_session
from pacerplus.core.paths import MODELS_DIR
from pacerplus.lifter.geometry import normalise, sixd_to_matrix

FORMAT = "pacerplus-lifter-onnx"
INPUT = "keypoints"
OUTPUTS = ("positions", "rotations")
SHIPPED = MODELS_DIR / "lifter" / "lifter.onnx"


class Lifter:
    """Normalised windows [B, W, 24, 3] float32 -> (positions [B, 24, 3], 6D rotations [B, 24, 6])."""

    def __init__(self, path: str | Path = SHIPPED, threads: int = 1):
        path = Path(path)
        self.session = open_session(path, threads, "lifter model not found (train one: `pacerplus train lifter`)")
        props = custom_metadata(self.session)
        if props.get("format") != FORMAT:
            raise InputError(f"{path}: not a pacerplus lifter (metadata format {props.get('format')!r}, expected {FORMAT!r})")
        meta: dict[str, Any] = {k: json.loads(v) for k, v in props.items() if k != "format"}
        if meta.get("joints") != list(SKELETON.names):
            raise InputError(f"{path}: built for another skeleton (joints {meta.get('joints')})")
        self.path = path
        self.meta = meta
        self.window = int(meta["window"])
        self.mean_pose = np.asarray(meta["mean_pose"], float) if "mean_pose" in meta else None  # [24, 3] model frame

    def run(self, x: np.ndarray, batch: int = 1024) -> tuple[np.ndarray, np.ndarray]:
        """Raw outputs for normalised windows x [B, W, 24, 3]."""
        x = np.ascontiguousarray(x, np.float32)
        if x.ndim != 4 or x.shape[1:] != (self.window, SKELETON.num_joints, 3):
            raise ValueError(f"lifter input must be [B, {self.window}, {SKELETON.num_joints}, 3], got {x.shape}")
        parts = [self.session.run(list(OUTPUTS), {INPUT: x[i:i + batch]}) for i in range(0, len(x), batch)]
        if not parts:
            return np.zeros((0, SKELETON.num_joints, 3), np.float32), np.zeros((0, SKELETON.num_joints, 6), np.float32)
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(positions [B, 24, 3] m, rotation matrices [B, 24, 3, 3]) for normalised windows."""
        pos, six = self.run(x)
        return pos.astype(np.float64), sixd_to_matrix(six)


def windows(features: np.ndarray, frame_index: np.ndarray, camera: np.ndarray, window: int) -> np.ndarray:
    """[F, W, 24, 3] the window around each row: rows of frames fi - W//2 .. fi + W//2 seen by the
    centre row's camera (other frames: zeros, as unseen)."""
    F = len(frame_index)
    h = window // 2
    row_of = {int(fi): r for r, fi in enumerate(frame_index)}
    out = np.zeros((F, window, *features.shape[1:]), np.float32)
    for r in range(F):
        if camera[r] < 0:
            continue
        for k in range(window):
            m = row_of.get(int(frame_index[r]) + k - h)
            if m is not None and camera[m] == camera[r]:
                out[r, k] = features[m]
    return out


def lift_keypoints(kp: dict[str, np.ndarray], intrinsics: dict[int, np.ndarray], lifter: Lifter) -> tuple[np.ndarray, np.ndarray]:
    """Per keypoints row: positions [F, 24, 3] (root-relative, m) and rotation matrices [F, 24, 3, 3]
    (joint 0 the pelvis, the others parent-relative) in the row's model frame (its box centre's ray);
    NaN where the row has no view (camera -1, no box, no confident keypoint).
    `kp`: keypoints.npz arrays (frame_index, camera, uv, conf, box); `intrinsics`: camera name ->
    (f_u, f_v, c_u, c_v, ...) as cameras.json's intrinsic_vector."""
    cam = np.asarray(kp["camera"], int)
    F, J = len(cam), SKELETON.num_joints
    intr = np.full((F, 4), np.nan)
    for f in range(F):
        if cam[f] >= 0:
            if int(cam[f]) not in intrinsics:
                raise InputError(f"keypoints row {f}: camera {int(cam[f])} has no calibration")
            intr[f] = np.asarray(intrinsics[int(cam[f])], float)[:4]
    feats = normalise(kp["uv"], kp["conf"], kp["box"], intr)
    seen = (cam >= 0) & (feats[..., 2] > 0).any(-1)
    pos = np.full((F, J, 3), np.nan)
    rot = np.full((F, J, 3, 3), np.nan)
    rows = np.flatnonzero(seen)
    if len(rows):
        x = windows(feats, np.asarray(kp["frame_index"]), np.where(seen, cam, -1), lifter.window)
        p, r = lifter(x[rows])
        pos[rows], rot[rows] = p, r
    return pos, rot
