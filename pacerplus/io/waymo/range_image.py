"""Range image <-> points, following the Waymo Open Dataset convention.

- A range image is [H, W, C]; channel 0 is range (m), 1 intensity, 2 elongation, 3 no-label zone.
  Only pixels with range > 0 are points.
- Beam inclinations come from the calibration in ascending order (either explicit ``values`` or
  uniform between ``min`` and ``max``, at row centres); they are reversed so that row 0 is the top
  beam (largest inclination).
- Column c has azimuth ``(2 * (W - c - 0.5) / W - 1) * pi - yaw`` in the sensor frame, where yaw is
  the extrinsic's heading ``atan2(E[1,0], E[0,0])``; so column 0 looks backwards (+pi in the
  vehicle frame) and azimuth decreases to the right.
- Sensor-frame point = range * (cos az cos inc, sin az cos inc, sin inc); the extrinsic
  (vehicle_from_lidar) maps it into the vehicle frame.
- With a per-pixel pose (lidar_pose: roll, pitch, yaw, x, y, z = world_from_vehicle at the time the
  pixel was fired) and the frame pose, each point is moved to the world with its own pose and back
  to the frame's vehicle frame (rolling-shutter compensation).

The inverse helpers (`ray_directions`, `pixel_of_points`, `range_image_from_points`) let a
simulated LiDAR write range images that `points_from_range_image` turns back into its points.
"""

from __future__ import annotations

import numpy as np


def beam_inclinations(height: int, inc_min: float, inc_max: float, values: np.ndarray | None = None) -> np.ndarray:
    """Calibration-order (ascending) inclinations [H]: explicit values, else uniform row centres."""
    if values is not None and len(values) > 0:
        inc = np.asarray(values, dtype=np.float64)
        if inc.shape != (height,):
            raise ValueError(f"beam inclination values have {inc.shape[0]} entries, range image has {height} rows")
        return inc
    return inc_min + (np.arange(height, dtype=np.float64) + 0.5) / height * (inc_max - inc_min)


def row_inclinations(inclinations: np.ndarray) -> np.ndarray:
    """Inclination of each range image row [H] (row 0 = top beam): the calibration order reversed."""
    return np.asarray(inclinations, dtype=np.float64)[::-1]


def extrinsic_yaw(extrinsic: np.ndarray) -> float:
    e = np.asarray(extrinsic, dtype=np.float64).reshape(4, 4)
    return float(np.arctan2(e[1, 0], e[0, 0]))


def column_azimuths(width: int, extrinsic: np.ndarray) -> np.ndarray:
    """Sensor-frame azimuth of each column [W]."""
    ratios = (width - np.arange(width, dtype=np.float64) - 0.5) / width
    return (ratios * 2.0 - 1.0) * np.pi - extrinsic_yaw(extrinsic)


def _sensor_directions(height: int, width: int, extrinsic: np.ndarray, inclinations: np.ndarray) -> np.ndarray:
    az = column_azimuths(width, extrinsic)[None, :]
    inc = row_inclinations(inclinations)[:, None]
    if inc.shape[0] != height:
        raise ValueError(f"{inc.shape[0]} inclinations for a range image of {height} rows")
    cos_inc = np.cos(inc)
    return np.stack(np.broadcast_arrays(np.cos(az) * cos_inc, np.sin(az) * cos_inc, np.sin(inc)), axis=-1)


def ray_directions(height: int, width: int, extrinsic: np.ndarray, inclinations: np.ndarray) -> np.ndarray:
    """Unit ray direction of every pixel in the vehicle frame [H, W, 3] (origin: extrinsic translation)."""
    e = np.asarray(extrinsic, dtype=np.float64).reshape(4, 4)
    return _sensor_directions(height, width, e, inclinations) @ e[:3, :3].T


def pose_matrices(pixel_pose: np.ndarray) -> np.ndarray:
    """[H, W, 6] (roll, pitch, yaw, x, y, z) -> [H, W, 4, 4] world_from_vehicle per pixel."""
    from scipy.spatial.transform import Rotation  # imported here: scipy is slow to import

    pp = np.asarray(pixel_pose, dtype=np.float64)
    flat = pp.reshape(-1, 6)
    rot = Rotation.from_euler("ZYX", flat[:, [2, 1, 0]]).as_matrix()  # R = Rz(yaw) Ry(pitch) Rx(roll)
    out = np.zeros((flat.shape[0], 4, 4))
    out[:, :3, :3] = rot
    out[:, :3, 3] = flat[:, 3:6]
    out[:, 3, 3] = 1.0
    return out.reshape(*pp.shape[:-1], 4, 4)


def range_image_cartesian(
    range_image: np.ndarray,
    extrinsic: np.ndarray,
    inclinations: np.ndarray,
    pixel_pose: np.ndarray | None = None,
    frame_pose: np.ndarray | None = None,
) -> np.ndarray:
    """Vehicle-frame xyz of every pixel [H, W, 3] (pixels with range <= 0 included)."""
    ri = np.asarray(range_image)
    rng = (ri[..., 0] if ri.ndim == 3 else ri).astype(np.float64)
    h, w = rng.shape
    e = np.asarray(extrinsic, dtype=np.float64).reshape(4, 4)
    pts = (_sensor_directions(h, w, e, inclinations) * rng[..., None]) @ e[:3, :3].T + e[:3, 3]
    if pixel_pose is not None:
        if frame_pose is None:
            raise ValueError("frame_pose is required with pixel_pose")
        world_from_pixel = pose_matrices(pixel_pose)
        pts = np.einsum("hwij,hwj->hwi", world_from_pixel[..., :3, :3], pts) + world_from_pixel[..., :3, 3]
        vehicle_from_world = np.linalg.inv(np.asarray(frame_pose, dtype=np.float64).reshape(4, 4))
        pts = pts @ vehicle_from_world[:3, :3].T + vehicle_from_world[:3, 3]
    return pts


def points_from_range_image(
    range_image: np.ndarray,
    extrinsic: np.ndarray,
    inclinations: np.ndarray,
    pixel_pose: np.ndarray | None = None,
    frame_pose: np.ndarray | None = None,
) -> np.ndarray:
    """Points [N, 3] (float64, vehicle frame) of the pixels with range > 0, in row-major pixel order.

    `inclinations` are in calibration (ascending) order, see `beam_inclinations`.
    """
    ri = np.asarray(range_image)
    rng = ri[..., 0] if ri.ndim == 3 else ri
    xyz = range_image_cartesian(ri, extrinsic, inclinations, pixel_pose, frame_pose)
    return xyz[rng > 0]


def pixel_of_points(
    points_vehicle: np.ndarray, extrinsic: np.ndarray, inclinations: np.ndarray, width: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(row, col, range) of the pixel whose ray is nearest each vehicle-frame point [N, 3]."""
    e = np.asarray(extrinsic, dtype=np.float64).reshape(4, 4)
    p = (np.asarray(points_vehicle, dtype=np.float64) - e[:3, 3]) @ e[:3, :3]  # sensor frame
    rng = np.linalg.norm(p, axis=-1)
    az = np.arctan2(p[:, 1], p[:, 0]) + extrinsic_yaw(e)
    az = np.mod(az + np.pi, 2 * np.pi) - np.pi  # (-pi, pi]
    ratio = (az / np.pi + 1.0) / 2.0
    col = np.mod(np.round(width - 0.5 - ratio * width).astype(np.int64), width)
    inc = np.arcsin(np.clip(p[:, 2] / np.maximum(rng, 1e-12), -1.0, 1.0))
    rows_inc = row_inclinations(inclinations)
    row = np.argmin(np.abs(rows_inc[None, :] - inc[:, None]), axis=1)
    return row, col, rng


def range_image_from_points(
    points_vehicle: np.ndarray, extrinsic: np.ndarray, inclinations: np.ndarray, height: int, width: int,
    channels: int = 4,
) -> np.ndarray:
    """A range image [H, W, channels] (float32) keeping the nearest point per pixel; other channels 0.

    The points come back from `points_from_range_image` along their pixel's ray (not exactly where
    they were); cast rays with `ray_directions` for an exact round trip.
    """
    row, col, rng = pixel_of_points(points_vehicle, extrinsic, inclinations, width)
    out = np.zeros((height, width, channels), dtype=np.float32)
    flat = np.full(height * width, np.inf)
    np.minimum.at(flat, row * width + col, rng)
    out[..., 0] = np.where(np.isfinite(flat), flat, 0.0).reshape(height, width)
    return out
