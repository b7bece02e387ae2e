"""Waymo-like camera and LiDAR calibrations, and the MuJoCo camera that renders a Waymo camera.

Waymo camera frame: x along the optical axis, y left, z up; u = c_u - f_u y / x, v = c_v - f_v z / x.
MuJoCo cameras look along their -z axis with +y up and +x right.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.io.waymo.range_image import beam_inclinations
from pacerplus.io.waymo.schema import CAMERA_NAMES
from pacerplus.synth.spec import CameraSpec, LidarSpec

CAMERA_IDS = {name: cid for cid, name in CAMERA_NAMES.items()}
TOP_LASER = 1

# Columns of MUJOCO_FROM_WAYMO: the MuJoCo camera axes (right, up, back) in the Waymo camera frame.
WAYMO_FROM_MUJOCO_CAM = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])

WAYMO_MOUNTS = {  # Waymo-like camera mountings on the vehicle (position m, yaw rad)
    "FRONT": ((1.55, 0.0, 2.10), 0.0),
    "FRONT_LEFT": ((1.50, 0.10, 2.10), np.pi / 4),
    "FRONT_RIGHT": ((1.50, -0.10, 2.10), -np.pi / 4),
    "SIDE_LEFT": ((1.30, 0.15, 2.10), np.pi / 2),
    "SIDE_RIGHT": ((1.30, -0.15, 2.10), -np.pi / 2),
}


def waymo_camera(name: str, hfov: float = 0.87, pitch: float = 0.03) -> CameraSpec:
    pos, yaw = WAYMO_MOUNTS[name]
    return CameraSpec(name=name, position=pos, yaw=float(yaw), pitch=pitch, hfov=hfov)


def intrinsic(cam: CameraSpec, width: int, height: int) -> np.ndarray:
    """[f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3]: square pixels, centred principal point, no distortion."""
    f = (width / 2.0) / np.tan(cam.hfov / 2.0)
    return np.array([f, f, width / 2.0, height / 2.0, 0.0, 0.0, 0.0, 0.0, 0.0])


def vehicle_from_camera(cam: CameraSpec) -> np.ndarray:
    """4x4 extrinsic: the Waymo camera frame in the vehicle frame."""
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("ZY", [cam.yaw, cam.pitch]).as_matrix()
    m[:3, 3] = cam.position
    return m


def mujoco_camera_quat(cam: CameraSpec) -> np.ndarray:
    """wxyz orientation of the MuJoCo camera in the vehicle (ego body) frame."""
    rot = vehicle_from_camera(cam)[:3, :3] @ WAYMO_FROM_MUJOCO_CAM
    x, y, z, w = Rotation.from_matrix(rot).as_quat()
    return np.array([w, x, y, z])


def fovy_degrees(cam: CameraSpec, width: int, height: int) -> float:
    f = intrinsic(cam, width, height)[1]
    return float(np.degrees(2.0 * np.arctan((height / 2.0) / f)))


def project(points_camera: np.ndarray, intr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (u, v) [N, 2] of Waymo camera-frame points [N, 3], and whether each is in front (x > 0)."""
    p = np.asarray(points_camera, float)
    x = np.where(p[:, 0] > 1e-6, p[:, 0], 1e-6)
    u = intr[2] - intr[0] * p[:, 1] / x
    v = intr[3] - intr[1] * p[:, 2] / x
    return np.stack([u, v], axis=1), p[:, 0] > 1e-6


def vehicle_from_lidar(lidar: LidarSpec) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = lidar.position
    return m


def lidar_inclinations(lidar: LidarSpec) -> np.ndarray:
    """Calibration-order (ascending) beam inclinations [beams], uniform between min and max."""
    return beam_inclinations(lidar.beams, lidar.inclination_min, lidar.inclination_max)
