"""Top LiDAR simulated with mujoco.mj_multiRay into a Waymo range image (row 0 = top beam)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.pipeline.waymo.range_image import ray_directions
from pacerplus.synth.scene import Scene
from pacerplus.synth.sensors import lidar_inclinations, vehicle_from_lidar
from pacerplus.synth.spec import LidarSpec

NO_RETURN = -1.0  # range of a pixel whose ray hit nothing within range
NOT_IN_NLZ = -1.0  # Waymo's no-label-zone channel: -1 outside every zone


@dataclass
class LidarScan:
    range_image: np.ndarray  # [H, W, 4] float32: range, intensity, elongation, is_in_nlz
    geom: np.ndarray  # [H, W] int: hit geom id, -1 for no return
    hits_world: np.ndarray  # [H, W, 3] world hit points (nan for no return)


class TopLidar:
    """Casts one scan per call from the ego pose; directions are fixed in the vehicle frame."""

    def __init__(self, spec: LidarSpec) -> None:
        self.spec = spec
        self.extrinsic = vehicle_from_lidar(spec)
        self.inclinations = lidar_inclinations(spec)
        self.dirs_vehicle = ray_directions(spec.beams, spec.columns, self.extrinsic, self.inclinations)

    def scan(self, scene: Scene, world_from_vehicle: np.ndarray) -> LidarScan:
        h, w = self.spec.beams, self.spec.columns
        rot, trans = world_from_vehicle[:3, :3], world_from_vehicle[:3, 3]
        origin = rot @ self.extrinsic[:3, 3] + trans
        dirs = self.dirs_vehicle.reshape(-1, 3) @ rot.T
        n = dirs.shape[0]
        geom = np.full(n, -1, dtype=np.int32)
        dist = np.full(n, -1.0)
        normal = np.zeros((n, 3))
        mujoco.mj_multiRay(scene.model, scene.data, origin, np.ascontiguousarray(dirs).ravel(), None, 1, -1,
                           geom, dist, normal.reshape(-1), n, self.spec.max_range)
        hit = (geom >= 0) & (dist > 0) & (dist <= self.spec.max_range)
        rng = np.where(hit, dist, NO_RETURN)
        cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs))
        intensity = np.where(hit, 0.1 + 0.6 * cos_inc * np.exp(-np.maximum(dist, 0) / 60.0), 0.0)
        img = np.stack([rng, intensity, np.zeros(n), np.full(n, NOT_IN_NLZ)], axis=-1).astype(np.float32)
        hits = np.where(hit[:, None], origin + dirs * dist[:, None], np.nan)
        return LidarScan(range_image=img.reshape(h, w, 4), geom=np.where(hit, geom, -1).reshape(h, w),
                         hits_world=hits.reshape(h, w, 3))
