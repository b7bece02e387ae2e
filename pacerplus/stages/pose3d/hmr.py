"""Optional adapter for a user-supplied human mesh recovery (HMR) ONNX model with SMPL pose output.

Config `pose3d.hmr` (empty `path` = not used). Expected tensors, checked at load time:
* input: one [N, 3, H, W] float image crop (RGB, (RGB - mean) / std), H x W = `input_size`;
* output: SMPL body pose for the 24 SMPL joints in SMPL order, either axis-angle [N, 72] /
  [N, 24, 3] or rotation matrices [N, 24, 3, 3] / [N, 216]; joint 0 is the global orientation in
  the camera's optical frame (x right, y down, z forward), as HMR/SPIN/HybrIK-style models give.

`decode` turns it into this skeleton's local rotations: SMPL order -> depth-first order, and the
SMPL body frame (y up, z facing, x to the body's left) -> the humanoid frame (x facing, y left,
z up) by R_h = C R_s C^T, with the global orientation left in the optical frame for pose3d.
"""

from __future__ import annotations


import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.core.rotations import from_scipy
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.pose3d.settings import HMRSettings

# humanoid <- SMPL body axes: x_h = z_s, y_h = x_s, z_h = y_s.
HUMANOID_FROM_SMPL = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def smpl_to_local_quat(rotmats_smpl: np.ndarray) -> np.ndarray:
    """[N, 24, 3, 3] SMPL-order rotations -> [N, 24, 4] skeleton-order local quats (wxyz).

    Joints 1..23 are re-expressed in the humanoid frame; joint 0 becomes (optical frame <- humanoid
    body), i.e. the SMPL global orientation times C^T."""
    N = len(rotmats_smpl)
    ordered = rotmats_smpl[:, SKELETON.smpl_order]
    C = HUMANOID_FROM_SMPL
    local = np.einsum("ab,njbc,dc->njad", C, ordered, C)
    local[:, 0] = ordered[:, 0] @ C.T
    return from_scipy(Rotation.from_matrix(local.reshape(-1, 3, 3)), (N, SKELETON.num_joints))


class HMRModel:
    """An HMR ONNX model checked against the expected tensors."""

    def __init__(self, cfg: HMRSettings, threads: int = 1) -> None:
        from pacerplus.core.artefacts import file_sha256
        from pacerplus.core.onnx import open_session

        self.cfg = cfg
        self.path = cfg.resolved_path()
        if not self.path.exists():
            raise InputError(f"{self.path}: HMR model file not found (pose3d.hmr.path)")
        if cfg.sha256 and file_sha256(self.path) != cfg.sha256.lower():
            raise InputError(f"{self.path}: sha256 {file_sha256(self.path)} does not match pose3d.hmr.sha256 {cfg.sha256}")
        self.session = open_session(self.path, threads, "HMR model file not found (pose3d.hmr.path)")
        self._check()

    def _fail(self, what: str) -> InputError:
        ins = ", ".join(f"{i.name} {i.shape}" for i in self.session.get_inputs())
        outs = ", ".join(f"{o.name} {o.shape}" for o in self.session.get_outputs())
        return InputError(f"{self.path}: not an HMR (SMPL pose) model: {what} (inputs: {ins}; outputs: {outs})")

    def _check(self) -> None:
        ins = self.session.get_inputs()
        w, h = self.cfg.input_size
        if len(ins) != 1 or len(ins[0].shape) != 4:
            raise self._fail("expected one rank-4 image input")
        dims = ins[0].shape[1:]
        if any(isinstance(g, int) and g != e for g, e in zip(dims, (3, h, w))):
            raise self._fail(f"input must be NCHW [N,3,{h},{w}] (pose3d.hmr.input_size)")
        self.input_name = ins[0].name
        self.fixed_batch = ins[0].shape[0] if isinstance(ins[0].shape[0], int) and ins[0].shape[0] > 0 else None
        self.pose_out = None
        for o in self.session.get_outputs():
            tail = [d for d in o.shape[1:]]
            if tail in ([72], [24, 3], [24, 3, 3], [216]):
                self.pose_out, self.pose_shape = o.name, tail
                break
        if self.pose_out is None:
            raise self._fail("expected an SMPL pose output [N,72], [N,24,3], [N,24,3,3] or [N,216]")

    def crop(self, image: np.ndarray, box: np.ndarray) -> np.ndarray:
        """The square-aspect crop of `box` with margin at the model's input size, RGB uint8."""
        w, h = self.cfg.input_size
        x0, y0, x1, y1 = (float(v) for v in box)
        side_h = max(y1 - y0, (x1 - x0) * h / w) * (1 + 2 * self.cfg.margin)
        s = h / side_h
        m = np.array([[s, 0, w / 2 - s * (x0 + x1) / 2], [0, s, h / 2 - s * (y0 + y1) / 2]])
        return cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))

    def infer(self, crops: np.ndarray) -> np.ndarray:
        """[N, 24, 4] skeleton-order local quats (root in the optical frame) for crops [N, H, W, 3]."""
        x = (crops.astype(np.float32) - np.asarray(self.cfg.mean, np.float32)) / np.asarray(self.cfg.std, np.float32)
        x = np.ascontiguousarray(x.transpose(0, 3, 1, 2))
        outs = []
        step = self.fixed_batch or 16
        for i in range(0, len(x), step):
            chunk = x[i : i + step]
            n = len(chunk)
            if self.fixed_batch and n < self.fixed_batch:
                chunk = np.concatenate([chunk, np.zeros((self.fixed_batch - n, *chunk.shape[1:]), chunk.dtype)])
            res = dict(zip([o.name for o in self.session.get_outputs()], self.session.run(None, {self.input_name: chunk})))
            outs.append(res[self.pose_out][:n])
        if not outs:
            return np.zeros((0, SKELETON.num_joints, 4))
        return self.decode(np.concatenate(outs))

    def decode(self, pose: np.ndarray) -> np.ndarray:
        N = len(pose)
        if self.pose_shape in ([72], [24, 3]):
            mats = Rotation.from_rotvec(pose.reshape(-1, 3).astype(np.float64)).as_matrix().reshape(N, 24, 3, 3)
        else:
            mats = pose.reshape(N, 24, 3, 3).astype(np.float64)
        return smpl_to_local_quat(mats)
