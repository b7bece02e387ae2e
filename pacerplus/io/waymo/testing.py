"""Small, valid Waymo v2 logs for tests: a car driving along x over flat ground, pedestrians walking.

`write_test_log(root, ...)` writes every component the reader knows (JPEG frames, range images
ray-cast against the ground plane, 3D boxes, 2D boxes, associations, keypoints) and returns a
`TestLog` with the ground truth used to make it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo import writer as w
from pacerplus.io.waymo.schema import TYPE_PEDESTRIAN, TYPE_VEHICLE

# A few Waymo keypoint types (keypoints.KeypointType) and their height above the ground (m).
KEYPOINTS = {1: 1.6, 5: 1.4, 13: 1.4, 8: 0.9, 16: 0.9, 10: 0.1, 18: 0.1}


@dataclass
class TestLog:
    root: Path
    segment: str
    timestamps: np.ndarray  # [F] micros
    world_from_vehicle: np.ndarray  # [F, 4, 4]
    pedestrians: dict[str, np.ndarray] = field(default_factory=dict)  # id -> [F, 3] world centre (nan = absent)
    lidar_extrinsic: np.ndarray = field(default_factory=lambda: np.eye(4))
    inclinations: np.ndarray = field(default_factory=lambda: np.zeros(0))


def _pose(x: float, y: float, z: float, yaw: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = Rotation.from_euler("z", yaw).as_matrix()
    m[:3, 3] = (x, y, z)
    return m


def camera_extrinsic(yaw: float = 0.0) -> np.ndarray:
    """vehicle_from_camera for a camera 1.5 m up looking along vehicle +x rotated by `yaw`."""
    return _pose(1.5, 0.0, 1.5, yaw)


def project(points_vehicle: np.ndarray, extrinsic: np.ndarray, intrinsic: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole projection (no distortion) of vehicle-frame points: (uv [N, 2], in front [N])."""
    cam = (points_vehicle - extrinsic[:3, 3]) @ extrinsic[:3, :3]
    x = np.maximum(cam[:, 0], 1e-6)
    u = intrinsic[2] - intrinsic[0] * cam[:, 1] / x
    v = intrinsic[3] - intrinsic[1] * cam[:, 2] / x
    return np.stack([u, v], axis=1), cam[:, 0] > 0.1


def _ground_range_image(world_from_vehicle: np.ndarray, extrinsic: np.ndarray, incl: np.ndarray,
                        height: int, width: int, max_range: float = 60.0) -> np.ndarray:
    """Range image of the ground plane z = 0 (world), cast along the pixel rays."""
    dirs = ri.ray_directions(height, width, extrinsic, incl) @ world_from_vehicle[:3, :3].T
    origin = world_from_vehicle[:3, :3] @ extrinsic[:3, 3] + world_from_vehicle[:3, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[2] / dirs[..., 2]
    t = np.where((t > 0) & (t < max_range), t, 0.0)
    out = np.zeros((height, width, 4), dtype=np.float32)
    out[..., 0] = t
    out[..., 1] = np.where(t > 0, 0.5, 0.0)
    return out


def write_test_log(
    root: str | Path,
    segment: str = "test_segment_0000",
    n_frames: int = 10,
    n_pedestrians: int = 2,
    cameras: tuple[int, ...] = (1,),
    image_size: tuple[int, int] = (96, 64),
    lidar_shape: tuple[int, int] = (16, 120),
    keypoints: bool = True,
    camera_labels: bool = True,
    lidar_pose: bool = False,
    lidar: bool = True,
    seed: int = 0,
    t0_micros: int = 1_600_000_000_000_000,
    pedestrian_ids: tuple[str, ...] | None = None,
    damaged_images: dict[int, str] | None = None,
) -> TestLog:
    """Write a small valid segment under `root`; deterministic for a given seed.

    `lidar=False` writes a camera-only log: no lidar, lidar_calibration or lidar_pose component.
    `pedestrian_ids` names the pedestrians (default ped_00, ped_01, ...; its length sets their number).
    `damaged_images` maps frame index -> a `damage_image` kind for that frame's images (all cameras).
    """
    rng = np.random.default_rng(seed)
    root = Path(root)
    width, height = image_size
    ts = t0_micros + np.arange(n_frames, dtype=np.int64) * 100_000
    ego_start = np.array([100.0, 50.0, 0.0]) + rng.normal(0, 1, 3) * [1, 1, 0]
    ego_yaw = 0.3
    poses = np.stack([
        _pose(*(ego_start + k * 0.5 * np.array([np.cos(ego_yaw), np.sin(ego_yaw), 0.0])), ego_yaw)
        for k in range(n_frames)
    ])
    f = 0.9 * width
    intrinsic = np.array([f, f, width / 2, height / 2, 0, 0, 0, 0, 0], dtype=np.float64)
    lidar_ext = _pose(1.0, 0.0, 2.0, 0.05)
    incl = np.linspace(np.deg2rad(-25), np.deg2rad(2), lidar_shape[0])
    log = TestLog(root, segment, ts, poses, lidar_extrinsic=lidar_ext, inclinations=incl)

    # Pedestrians: start ahead of the car in the world, walk at ~1.2 m/s.
    peds = {}
    if pedestrian_ids is not None:
        n_pedestrians = len(pedestrian_ids)
    for p in range(n_pedestrians):
        start = poses[0] @ np.array([8.0 + 3 * p, 2.0 - 2.5 * p + rng.normal(0, 0.2), 0.0, 1.0])
        heading = rng.uniform(-np.pi, np.pi)
        vel = 1.2 * np.array([np.cos(heading), np.sin(heading), 0.0])
        centres = start[:3] + np.arange(n_frames)[:, None] * 0.1 * vel + np.array([0.0, 0.0, 0.9])
        first = p  # pedestrian p appears from frame p on
        centres[:first] = np.nan
        pid = f"ped_{p:02d}" if pedestrian_ids is None else pedestrian_ids[p]
        peds[pid] = (centres, heading, vel)
        log.pedestrians[pid] = centres

    with w.SegmentWriter(root, segment) as out:
        for cam in cameras:
            out.add("camera_calibration", w.camera_calibration_row(cam, intrinsic, camera_extrinsic(0.0), width, height))
        if lidar:
            out.add("lidar_calibration", w.lidar_calibration_row(1, lidar_ext, incl[0], incl[-1], incl))
        for folder in ("camera_box", "camera_hkp", "lidar_hkp", "camera_to_lidar_box_association"):
            if (folder != "camera_box" or camera_labels) and (keypoints or not folder.endswith("hkp")):
                if folder != "camera_to_lidar_box_association" or camera_labels:
                    out.declare(folder)
        for k, t in enumerate(ts):
            pose = poses[k]
            vehicle_from_world = np.linalg.inv(pose)
            out.add("vehicle_pose", w.vehicle_pose_row(t, pose))
            # A parked car, to check the pedestrian filter.
            car = vehicle_from_world @ (poses[0] @ np.array([15.0, -4.0, 0.8, 1.0]))
            out.add("lidar_box", w.lidar_box_row(t, "car_00", car[:3], (4.5, 1.9, 1.6), 0.0, TYPE_VEHICLE))
            img = np.full((height, width, 3), 90, dtype=np.uint8)
            for pid, (centres, heading, vel) in peds.items():
                if np.isnan(centres[k, 0]):
                    continue
                c = vehicle_from_world @ np.append(centres[k], 1.0)
                yaw_v = heading - ego_yaw
                speed_v = vehicle_from_world[:3, :3] @ vel
                out.add("lidar_box", w.lidar_box_row(t, pid, c[:3], (0.6, 0.6, 1.8), _wrap(yaw_v), TYPE_PEDESTRIAN,
                                                     speed=speed_v, acceleration=(0, 0, 0), num_lidar_points=40))
                kp_xyz = np.array([c[:3] + [0, 0, h - 0.9] for h in KEYPOINTS.values()])
                if keypoints:
                    out.add("lidar_hkp", w.lidar_hkp_row(t, pid, list(KEYPOINTS), kp_xyz, [False] * len(KEYPOINTS)))
                rot = Rotation.from_euler("z", yaw_v).as_matrix()
                corners = c[:3] + np.array([[dx, dy, dz] for dx in (-.3, .3) for dy in (-.3, .3) for dz in (-.9, .9)]) @ rot.T
                for cam in cameras:
                    uv, front = project(corners, camera_extrinsic(0.0), intrinsic)
                    if not front.all():
                        continue
                    lo, hi = np.clip(uv.min(0), 0, [width, height]), np.clip(uv.max(0), 0, [width, height])
                    if np.any(hi - lo < 1):
                        continue
                    cv2.rectangle(img, tuple(int(v) for v in lo), tuple(int(v) for v in hi), (200, 60, 60), -1)
                    if not camera_labels:
                        continue
                    cid = f"cam_{pid}"
                    out.add("camera_box", w.camera_box_row(t, cam, cid, (lo + hi) / 2, hi - lo, TYPE_PEDESTRIAN))
                    out.add("camera_to_lidar_box_association", w.association_row(t, cam, cid, pid))
                    if keypoints:
                        kuv, _ = project(kp_xyz, camera_extrinsic(0.0), intrinsic)
                        cam_xyz = (kp_xyz - camera_extrinsic(0.0)[:3, 3]) @ camera_extrinsic(0.0)[:3, :3]
                        occluded = [i % 3 == 0 for i in range(len(KEYPOINTS))]
                        out.add("camera_hkp", w.camera_hkp_row(t, cam, cid, list(KEYPOINTS), kuv, occluded, cam_xyz))
            ok, jpeg = cv2.imencode(".jpg", img)
            for cam in cameras:
                data = jpeg.tobytes()
                if damaged_images and k in damaged_images:
                    data = damage_image(data, damaged_images[k])
                out.add("camera_image", w.camera_image_row(t, cam, data, pose))
            if not lidar:
                continue
            r1 = _ground_range_image(pose, lidar_ext, incl, *lidar_shape)
            out.add("lidar", w.lidar_row(t, 1, r1))
            if lidar_pose:
                pp = np.zeros((*lidar_shape, 6), dtype=np.float32)
                pp[..., 2] = ego_yaw
                pp[..., 3:6] = pose[:3, 3]
                out.add("lidar_pose", w.lidar_pose_row(t, 1, pp))
    return log


def damage_image(jpeg: bytes, kind: str) -> bytes:
    """A damaged copy of JPEG bytes: 'corrupt' (bytes inside the scan overwritten: it still decodes,
    with a libjpeg warning), 'truncated' (cut in half: undecodable), 'empty' (0 bytes),
    'garbage' (not an image) or 'tiny' (a valid 1x1 JPEG: not the calibrated size)."""
    if kind == "corrupt":
        data = bytearray(jpeg)
        mid = (jpeg.index(b"\xff\xda") + len(jpeg)) // 2
        data[mid:mid + 2] = b"\xff\xd9"  # an end-of-image marker inside the scan
        return bytes(data)
    if kind == "truncated":
        return jpeg[: len(jpeg) // 2]
    if kind == "empty":
        return b""
    if kind == "garbage":
        return b"not a jpeg"
    if kind == "tiny":
        return cv2.imencode(".jpg", np.full((1, 1, 3), 90, np.uint8))[1].tobytes()
    raise ValueError(f"unknown image damage {kind!r}")


def _wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)
