"""Model-frame 3D landmarks -> world-oriented vectors, per frame, through the camera that saw them.

BlazePose's world landmarks are hip-centred metres in the crop's view: x image right, y image
down, z away from the camera. A crop looks along the ray through the box centre, not the optical
axis, so the vectors are first turned from the optical axis onto that ray, then by the camera's
extrinsic and the ego pose into the world (docs/CONVENTIONS.md: Waymo camera frame x forward, y left,
z up; pinhole u = c_u - f_u y / x, v = c_v - f_v z / x).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Waymo camera frame <- model (image-aligned) frame: forward = z, left = -x, up = -y.
CAMERA_FROM_MODEL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def ray_direction(uv: np.ndarray, intrinsic: np.ndarray) -> np.ndarray:
    """Unit ray [..., 3] in the Waymo camera frame through pixel(s) uv [..., 2] (no distortion)."""
    f_u, f_v, c_u, c_v = intrinsic[:4]
    uv = np.asarray(uv, float)
    d = np.stack([np.ones(uv.shape[:-1]), (c_u - uv[..., 0]) / f_u, (c_v - uv[..., 1]) / f_v], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def ray_rotation(direction: np.ndarray) -> np.ndarray:
    """[3, 3] the smallest rotation taking the optical axis (+x) onto `direction`."""
    rot, _ = Rotation.align_vectors(np.asarray(direction, float)[None], np.array([[1.0, 0.0, 0.0]]))
    return rot.as_matrix()


def world_from_model(box_centre_uv: np.ndarray, intrinsic: np.ndarray, vehicle_from_camera: np.ndarray,
                     world_from_vehicle: np.ndarray) -> np.ndarray:
    """[3, 3] rotation: model-frame vectors of a crop centred at `box_centre_uv` -> world vectors."""
    ray = ray_rotation(ray_direction(box_centre_uv, intrinsic))
    return world_from_vehicle[:3, :3] @ vehicle_from_camera[:3, :3] @ ray @ CAMERA_FROM_MODEL
