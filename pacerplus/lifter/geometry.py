"""The lifter's frames and input normalisation, shared by the training data and the run-time wrapper.

Frames. The *optical* frame of a camera: x image right, y image down, z forward (pinhole
u = c_u + f_u x / z, v = c_v + f_v y / z). The *model* frame of a person box: the optical frame
turned by the smallest rotation taking the optical axis onto the ray through the box centre, i.e.
the frame of a virtual camera looking straight at the person. It is BlazePose's model frame (x
image right, y down, z away from the camera; pacerplus/stages/pose3d/camera.py), so
`world_from_model(box centre, ...)` turns the lifter's outputs into the world as it does
BlazePose's joints3d.

Input. Per frame, every keypoint's ray through the intrinsics ((u - c_u) / f_u, (v - c_v) / f_v, 1)
is turned into the model frame and projected there, then divided by the box height in the same
units (box height px / f_v): any intrinsics and image size give the same numbers for the same
view. Keypoints with confidence 0 (or no pixel) are (0, 0, 0).
"""

from __future__ import annotations

import numpy as np

FEATURES = 3  # per keypoint: x, y (normalised), confidence


def ray_rotation_optical(rays: np.ndarray) -> np.ndarray:
    """[..., 3, 3] smallest rotations taking the optical axis (0, 0, 1) onto the unit rays [..., 3]."""
    d = np.asarray(rays, float)
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(np.broadcast_to(z, d.shape), d)  # (-d_y, d_x, 0)
    s = np.linalg.norm(axis, axis=-1)
    c = d[..., 2]
    k = np.where(s[..., None] > 1e-12, axis / np.maximum(s, 1e-12)[..., None], np.array([1.0, 0.0, 0.0]))
    K = np.zeros((*d.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    eye = np.broadcast_to(np.eye(3), K.shape)
    return eye + s[..., None, None] * K + (1.0 - c)[..., None, None] * (K @ K)


def box_centre(box: np.ndarray) -> np.ndarray:
    """[..., 2] centre (u, v) of boxes [..., 4] (x0, y0, x1, y1)."""
    box = np.asarray(box, float)
    return np.stack([(box[..., 0] + box[..., 2]) / 2, (box[..., 1] + box[..., 3]) / 2], -1)


def model_from_optical(box: np.ndarray, intrinsic: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotation optical-frame vectors -> model-frame vectors for boxes [..., 4] seen
    through intrinsics [..., 4] (f_u, f_v, c_u, c_v)."""
    f_u, f_v, c_u, c_v = (intrinsic[..., i] for i in range(4))
    c = box_centre(box)
    ray = np.stack([(c[..., 0] - c_u) / f_u, (c[..., 1] - c_v) / f_v, np.ones_like(f_u)], -1)
    return np.swapaxes(ray_rotation_optical(ray), -1, -2)


def normalise(uv: np.ndarray, conf: np.ndarray, box: np.ndarray, intrinsic: np.ndarray) -> np.ndarray:
    """Network input [..., J, 3] from keypoint pixels uv [..., J, 2], confidences [..., J], person
    boxes [..., 4] (px) and intrinsics [..., 4] (f_u, f_v, c_u, c_v). Non-finite inputs and
    confidence <= 0 give (0, 0, 0); so does a frame whose box is not finite."""
    uv = np.asarray(uv, float)
    conf = np.asarray(conf, float)
    box = np.asarray(box, float)
    intrinsic = np.broadcast_to(np.asarray(intrinsic, float), (*box.shape[:-1], 4))
    ok_frame = np.isfinite(box).all(-1) & np.isfinite(intrinsic).all(-1) & (box[..., 3] > box[..., 1])
    safe_box = np.where(ok_frame[..., None], box, np.array([0.0, 0.0, 1.0, 1.0]))
    safe_in = np.where(ok_frame[..., None], intrinsic, np.array([1.0, 1.0, 0.0, 0.0]))
    f_u, f_v, c_u, c_v = (safe_in[..., i, None] for i in range(4))
    rays = np.stack([(uv[..., 0] - c_u) / f_u, (uv[..., 1] - c_v) / f_v, np.ones(uv.shape[:-1])], -1)
    rot = model_from_optical(safe_box, safe_in)  # [..., 3, 3]
    m = rays @ np.swapaxes(rot, -1, -2)
    scale = (safe_box[..., 3] - safe_box[..., 1]) / safe_in[..., 1]
    xy = m[..., :2] / m[..., 2:3] / scale[..., None, None]
    ok = ok_frame[..., None] & np.isfinite(xy).all(-1) & np.isfinite(conf) & (conf > 0) & (m[..., 2] > 0)
    out = np.zeros((*uv.shape[:-1], FEATURES))
    out[..., :2] = np.where(ok[..., None], xy, 0.0)
    out[..., 2] = np.where(ok, np.clip(conf, 0.0, 1.0), 0.0)
    return out


# -- 6D rotations (first two columns of the matrix; Zhou et al. 2019) --------------------------
def matrix_to_6d(m: np.ndarray) -> np.ndarray:
    """[..., 6] the first two columns of rotation matrices [..., 3, 3] (column-major)."""
    return np.concatenate([m[..., :, 0], m[..., :, 1]], -1)


def sixd_to_matrix(x: np.ndarray) -> np.ndarray:
    """[..., 3, 3] rotation matrices from 6D vectors [..., 6] (Gram-Schmidt)."""
    x = np.asarray(x, float)
    a, b = x[..., :3], x[..., 3:]
    c0 = a / np.maximum(np.linalg.norm(a, axis=-1, keepdims=True), 1e-9)
    b = b - (c0 * b).sum(-1, keepdims=True) * c0
    c1 = b / np.maximum(np.linalg.norm(b, axis=-1, keepdims=True), 1e-9)
    c2 = np.cross(c0, c1)
    return np.stack([c0, c1, c2], -1)
