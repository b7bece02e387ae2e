"""Top LiDAR simulated with mujoco.mj_multiRay into a Waymo range image (row 0 = top beam).

With `LidarSpec.noise` (spec.LidarNoise) each pixel casts a small cone of sub-rays (beam
divergence: a mixed range at edges), returns are dropped at random (more at grazing incidence and
far range) and the ranges get Gaussian noise; without it every pixel is one exact ray.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.io.waymo.range_image import ray_directions
from pacerplus.synth.scene import Scene
from pacerplus.synth.sensors import lidar_inclinations, vehicle_from_lidar
from pacerplus.synth.spec import LidarNoise, LidarSpec

NO_RETURN = -1.0  # range of a pixel whose ray hit nothing within range
NOT_IN_NLZ = -1.0  # Waymo's no-label-zone channel: -1 outside every zone
STATIC_GROUPS = np.array([1, 1, 0, 0, 0, 0], np.uint8)  # terrain, props (decals excluded)
PED_GROUPS = np.array([0, 0, 1, 0, 0, 0], np.uint8)


@dataclass
class LidarScan:
    range_image: np.ndarray  # [H, W, 4] float32: range, intensity, elongation, is_in_nlz
    geom: np.ndarray  # [H, W] int: hit geom id, -1 for no return
    hits_world: np.ndarray  # [H, W, 3] world hit points (nan for no return)


def sub_ray_directions(dirs: np.ndarray, noise: LidarNoise) -> np.ndarray:
    """[S, N, 3] unit directions: row 0 the pixels' own `dirs` [N, 3], then noise.sub_rays - 1 rays
    evenly on a ring at half the divergence angle around each."""
    n_ring = max(int(noise.sub_rays) - 1, 0)
    if n_ring == 0 or noise.divergence <= 0:
        return dirs[None].copy()
    up = np.broadcast_to([0.0, 0.0, 1.0], dirs.shape)
    u = np.cross(dirs, up)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(u, dirs)
    t = np.tan(0.5 * noise.divergence)
    out = [dirs]
    for a in 2 * np.pi * np.arange(n_ring) / n_ring:
        d = dirs + t * (np.cos(a) * u + np.sin(a) * v)
        out.append(d / np.linalg.norm(d, axis=1, keepdims=True))
    return np.stack(out)


def _rng_seed(seed: int | tuple[int, str]) -> list[int]:
    if isinstance(seed, tuple):
        return [int(seed[0]) % (1 << 63), zlib.crc32(str(seed[1]).encode())]
    return [int(seed) % (1 << 63)]


def _edges(geom: np.ndarray) -> np.ndarray:
    """[H, W] bool: pixels whose geom (-1 = no return) differs from one of their 8 neighbours'
    (columns wrap around: the scan is a full turn)."""
    out = np.zeros(geom.shape, bool)
    padded = np.pad(geom, ((1, 1), (0, 0)), mode="edge")
    for dr in (-1, 0, 1):
        rows = padded[1 + dr: 1 + dr + geom.shape[0]]
        for dc in (-1, 0, 1):
            if dr or dc:
                out |= np.roll(rows, dc, axis=1) != geom
    return out


class TopLidar:
    """Casts one scan per call from the ego pose; directions are fixed in the vehicle frame.

    `seed` (an int, or (seed, scenario name)) drives the noise's random draws, one set per scan in
    call order."""

    def __init__(self, spec: LidarSpec, seed: int | tuple[int, str] = 0) -> None:
        self.spec = spec
        self.extrinsic = vehicle_from_lidar(spec)
        self.inclinations = lidar_inclinations(spec)
        self.dirs_vehicle = ray_directions(spec.beams, spec.columns, self.extrinsic, self.inclinations)
        self.rng = np.random.default_rng(_rng_seed(seed))
        self.sub_vehicle = (None if spec.noise is None else
                            sub_ray_directions(self.dirs_vehicle.reshape(-1, 3), spec.noise))  # [S, N, 3]
        self._sub: tuple[bytes, np.ndarray] | None = None  # last world sub-ray directions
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
        if self.spec.noise is not None:
            return self._noisy_scan(scene, world_from_vehicle, ped_boxes)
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

    def _noisy_scan(self, scene: Scene, world_from_vehicle: np.ndarray, ped_boxes: list[np.ndarray] | None) -> LidarScan:
        """`scan` with spec.noise: sub-rays per pixel, mixed range, dropout, range noise.

        Sub-rays are cast only where they can differ: pixels next to a change of static geom (or of
        hit / no hit) and the pixels towards the pedestrians; elsewhere the pixel's own ray stands for
        all of them (inside one surface their mean range is the centre's within 5 mm for 99 % of the
        pixels nearer than 25 m, tested; what this misses: an object thinner than the gap between
        pixel centres that only a sub-ray meets, and the ground footprint's range spread far away)."""
        noise = self.spec.noise
        h, w = self.spec.beams, self.spec.columns
        rot, trans = world_from_vehicle[:3, :3], world_from_vehicle[:3, 3]
        origin = rot @ self.extrinsic[:3, 3] + trans
        rot_key = np.ascontiguousarray(rot).tobytes()
        sub = self._sub_world(rot, rot_key)  # [S, N, 3]
        S, n = sub.shape[:2]
        dirs = sub[0]
        geom, dist, normal, edges, sub_e = self._static_sub_cast(scene, origin, sub, np.ascontiguousarray(world_from_vehicle).tobytes())
        pix = np.arange(n) if ped_boxes is None else self._rays_towards(origin, dirs, ped_boxes, rot_key)
        act = np.union1d(edges, pix)  # pixels whose sub-rays count
        pos_e, pos_p = np.searchsorted(act, edges), np.searchsorted(act, pix)
        ga, da = np.repeat(geom[act][None], S, 0), np.repeat(dist[act][None], S, 0)
        na = np.repeat(normal[act][None], S, 0)
        ga[:, pos_e], da[:, pos_e], na[:, pos_e] = sub_e
        new = pix[~np.isin(pix, edges, assume_unique=True)]
        if len(new) and S > 1:  # static returns of these pixels' sub-rays (cast only now)
            g, d, nn = self._cast(scene, origin, np.ascontiguousarray(sub[1:, new].reshape(-1, 3)), STATIC_GROUPS)
            k = np.searchsorted(act, new)
            ga[1:, k], da[1:, k], na[1:, k] = g.reshape(S - 1, -1), d.reshape(S - 1, -1), nn.reshape(S - 1, -1, 3)
        if len(pix):
            g2, d2, n2 = self._cast(scene, origin, np.ascontiguousarray(sub[:, pix].reshape(-1, 3)), PED_GROUPS)
            g2, d2, n2 = g2.reshape(S, -1), d2.reshape(S, -1), n2.reshape(S, -1, 3)
            nearer = (g2 >= 0) & ((ga[:, pos_p] < 0) | (d2 < da[:, pos_p]))
            rows, k = np.nonzero(nearer)
            ga[rows, pos_p[k]], da[rows, pos_p[k]], na[rows, pos_p[k]] = g2[rows, k], d2[rows, k], n2[rows, k]
        # the pixels' returns: the mean range of the sub-rays that hit, where at least half of them do
        hit_a = (ga >= 0) & (da > 0) & (da <= self.spec.max_range)
        n_hit = hit_a.sum(axis=0)
        mean = np.where(hit_a, da, 0.0).sum(axis=0) / np.maximum(n_hit, 1)
        pick = np.argmin(np.where(hit_a, np.abs(da - mean), np.inf), axis=0)  # the sub-ray nearest the mixed range
        cols = np.arange(len(act))
        ok = (geom >= 0) & (dist > 0) & (dist <= self.spec.max_range)
        ok[act] = 2 * n_hit >= S
        dist[act], geom[act], normal[act] = mean, ga[pick, cols], na[pick, cols]
        cos_inc = np.abs(np.einsum("ij,ij->i", normal, dirs))
        p_drop = noise.dropout + noise.dropout_grazing * (1.0 - cos_inc) + noise.dropout_far * dist / self.spec.max_range
        u, z = self.rng.random(n), self.rng.standard_normal(n)
        ok &= u >= p_drop
        rng = np.where(ok, np.maximum(dist + noise.range_sigma * z, 0.01), NO_RETURN)
        intensity = np.where(ok, 0.1 + 0.6 * cos_inc * np.exp(-np.maximum(rng, 0) / 60.0), 0.0)
        img = np.stack([rng, intensity, np.zeros(n), np.full(n, NOT_IN_NLZ)], axis=-1).astype(np.float32)
        hits = np.where(ok[:, None], origin + dirs * rng[:, None], np.nan)
        return LidarScan(range_image=img.reshape(h, w, 4), geom=np.where(ok, geom, -1).reshape(h, w),
                         hits_world=hits.reshape(h, w, 3))

    def _sub_world(self, rot: np.ndarray, rot_key: bytes) -> np.ndarray:
        """[S, N, 3] world sub-ray directions, computed again only when the ego turned."""
        if self._sub is None or self._sub[0] != rot_key:
            self._sub = (rot_key, np.ascontiguousarray(self.sub_vehicle @ rot.T))
        return self._sub[1]

    def _static_sub_cast(self, scene: Scene, origin: np.ndarray, sub: np.ndarray, pose_key: bytes):
        """Static returns of the pixels' own rays (geom, dist [N], normal [N, 3]), the pixels next to
        a static edge (_edges) and their sub-rays' returns ([S, E] each, row 0 the own ray's).
        Copies of a cache kept while the scene and the ego pose stay the same."""
        key = (id(scene.model), pose_key, "sub")
        if self._static is None or self._static[0] != key:
            S, n = sub.shape[:2]
            g0, d0, n0 = self._cast(scene, origin, np.ascontiguousarray(sub[0]), STATIC_GROUPS)
            e = (np.flatnonzero(_edges(g0.reshape(self.spec.beams, self.spec.columns)).reshape(-1)) if S > 1
                 else np.zeros(0, int))
            ge, de, ne = np.repeat(g0[e][None], S, 0), np.repeat(d0[e][None], S, 0), np.repeat(n0[e][None], S, 0)
            if len(e):
                g, d, nn = self._cast(scene, origin, np.ascontiguousarray(sub[1:, e].reshape(-1, 3)), STATIC_GROUPS)
                ge[1:], de[1:], ne[1:] = g.reshape(S - 1, -1), d.reshape(S - 1, -1), nn.reshape(S - 1, -1, 3)
            self._static = (key, (g0, d0, n0, e, (ge, de, ne)))
        g0, d0, n0, e, sub_e = self._static[1]
        return g0.copy(), d0.copy(), n0.copy(), e, sub_e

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
