"""Top LiDAR simulated with mujoco.mj_multiRay into a Waymo range image (row 0 = top beam)."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.io.waymo.range_image import ray_directions
from pacerplus.synth.scene import Scene
from pacerplus.synth.sensors import lidar_inclinations, vehicle_from_lidar
from pacerplus.synth.spec import LidarSpec

NO_RETURN = -1.0  # range of a pixel whose ray hit nothing within range
NOT_IN_NLZ = -1.0  # Waymo's no-label-zone channel: -1 outside every zone
STATIC_GROUPS = np.array([1, 1, 0, 0, 0, 0], np.uint8)  # terrain, props (decals excluded)
PED_GROUPS = np.array([0, 0, 1, 0, 0, 0], np.uint8)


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
        self._static: tuple[tuple, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None  # last static cast
        self._angles: tuple[bytes, np.ndarray, np.ndarray] | None = None  # last rays' world azimuth, elevation

    def _static_cast(self, scene: Scene, origin: np.ndarray, dirs: np.ndarray, pose_key: bytes):
        """Static geometry hits (copies); cast again only for another scene or ego pose (statics never move)."""
        key = (id(scene.model), pose_key)
        if self._static is None or self._static[0] != key:
            self._static = (key, self._cast(scene, origin, dirs, STATIC_GROUPS))
        return tuple(a.copy() for a in self._static[1])

    def scan(self, scene: Scene, world_from_vehicle: np.ndarray, ped_boxes: list[np.ndarray] | None = None) -> LidarScan:
        """One scan. Static geometry (terrain, props) takes every ray (cast again only when the ego
        moved); pedestrians only the rays inside their boxes' angular extent (`ped_boxes`: world
        corners [8, 3] each; None = all rays)."""
        h, w = self.spec.beams, self.spec.columns
        rot, trans = world_from_vehicle[:3, :3], world_from_vehicle[:3, 3]
        origin = rot @ self.extrinsic[:3, 3] + trans
        dirs = np.ascontiguousarray(self.dirs_vehicle.reshape(-1, 3) @ rot.T)
        geom, dist, normal = self._static_cast(scene, origin, dirs, np.ascontiguousarray(world_from_vehicle).tobytes())
        rays = (np.arange(len(dirs)) if ped_boxes is None
                else self._rays_towards(origin, dirs, ped_boxes, np.ascontiguousarray(rot).tobytes()))
        if len(rays):
            g2, d2, n2 = self._cast(scene, origin, np.ascontiguousarray(dirs[rays]), PED_GROUPS)
            nearer = (g2 >= 0) & ((geom[rays] < 0) | (d2 < dist[rays]))
            idx = rays[nearer]
            geom[idx], dist[idx], normal[idx] = g2[nearer], d2[nearer], n2[nearer]
        hit = (geom >= 0) & (dist > 0) & (dist <= self.spec.max_range)
        n = len(dirs)
        rng = np.where(hit, dist, NO_RETURN)
        cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs))
        intensity = np.where(hit, 0.1 + 0.6 * cos_inc * np.exp(-np.maximum(dist, 0) / 60.0), 0.0)
        img = np.stack([rng, intensity, np.zeros(n), np.full(n, NOT_IN_NLZ)], axis=-1).astype(np.float32)
        hits = np.where(hit[:, None], origin + dirs * dist[:, None], np.nan)
        return LidarScan(range_image=img.reshape(h, w, 4), geom=np.where(hit, geom, -1).reshape(h, w),
                         hits_world=hits.reshape(h, w, 3))

    def _cast(self, scene: Scene, origin: np.ndarray, dirs: np.ndarray, groups: np.ndarray):
        n = len(dirs)
        geom = np.full(n, -1, dtype=np.int32)
        dist = np.full(n, -1.0)
        normal = np.zeros((n, 3))
        mujoco.mj_multiRay(scene.model, scene.data, origin, dirs.reshape(-1), groups, 1, -1, geom, dist,
                           normal.reshape(-1), n, self.spec.max_range)
        return geom, dist, normal

    def _ray_angles(self, dirs: np.ndarray, rot_key: bytes) -> tuple[np.ndarray, np.ndarray]:
        """World azimuth and elevation [n] of the rays, computed again only when the ego turned."""
        if self._angles is None or self._angles[0] != rot_key:
            az = np.arctan2(dirs[:, 1], dirs[:, 0])
            el = np.arcsin(np.clip(dirs[:, 2], -1.0, 1.0))
            self._angles = (rot_key, az, el)
        return self._angles[1], self._angles[2]

    def _rays_towards(self, origin: np.ndarray, dirs: np.ndarray, boxes: list[np.ndarray], rot_key: bytes = b"",
                      pad: float = 0.02) -> np.ndarray:
        """Indices of the rays whose direction falls inside any box's angular bounds (padded, rad)."""
        az, el = self._ray_angles(dirs, rot_key) if rot_key else (np.arctan2(dirs[:, 1], dirs[:, 0]),
                                                                  np.arcsin(np.clip(dirs[:, 2], -1.0, 1.0)))
        keep = np.zeros(len(dirs), bool)
        for corners in boxes:
            v = corners - origin
            caz = np.arctan2(v[:, 1], v[:, 0])
            centre = np.arctan2(np.sin(caz).mean(), np.cos(caz).mean())
            rel = np.angle(np.exp(1j * (caz - centre)))
            cel = np.arctan2(v[:, 2], np.linalg.norm(v[:, :2], axis=1))
            if np.linalg.norm(v[:, :2], axis=1).min() < 1.0:  # the LiDAR is next to it: take every ray
                return np.arange(len(dirs))
            band = np.flatnonzero((el >= cel.min() - pad) & (el <= cel.max() + pad))  # azimuths only within it
            d_az = np.angle(np.exp(1j * (az[band] - centre)))
            keep[band[(d_az >= rel.min() - pad) & (d_az <= rel.max() + pad)]] = True
        return np.flatnonzero(keep)
