"""The video's camera: intrinsics (given or from the field of view), its mounting above flat ground
(height, pitch), pixels back-projected onto the ground, and height / pitch estimated from people.

Frames: the log's vehicle frame has its origin on the ground below the camera, x along the view
(level), y left, z up. The camera frame is Waymo's (x along the optical axis, y left, z up),
pitched down by `pitch` about y; no roll. u = c_u - f_u y / x, v = c_v - f_v z / x.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from pacerplus.core.errors import InputError, UsageError

FOV_RANGE = (20.0, 150.0)  # degrees, horizontal
DEFAULT_FOV = 60.0  # degrees, horizontal: a typical phone / dash camera
DEFAULT_HEIGHT = 1.5  # m: used when too few people are seen to estimate it
PERSON_HEIGHT = 1.70  # m: the mean standing height people are assumed to have
MIN_HEAD_DROP = 0.2  # m: a camera nearer head height than this places no one from the head


@dataclass(frozen=True)
class Camera:
    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    mount_height: float  # m above the ground
    pitch: float  # rad, + = looking down

    def intrinsic(self) -> list[float]:
        """Waymo's [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3] (no distortion)."""
        return [self.fx, self.fy, self.cx, self.cy, 0.0, 0.0, 0.0, 0.0, 0.0]

    def rotation(self) -> np.ndarray:
        """vehicle_from_camera rotation: a pitch down about y."""
        c, s = np.cos(self.pitch), np.sin(self.pitch)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def extrinsic(self) -> np.ndarray:
        """4x4 vehicle_from_camera."""
        m = np.eye(4)
        m[:3, :3] = self.rotation()
        m[2, 3] = self.mount_height
        return m

    def rays(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """[N, 3] ray directions in the vehicle frame through pixels (u, v)."""
        d = np.stack([np.ones_like(u, dtype=float), -(np.asarray(u) - self.cx) / self.fx,
                      -(np.asarray(v) - self.cy) / self.fy], axis=-1)
        return d @ self.rotation().T

    def ground_points(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Ground (z = 0) points [N, 3] under pixels (u, v), and which rays reach the ground [N]."""
        d = self.rays(np.atleast_1d(u), np.atleast_1d(v))
        down = d[:, 2] < -1e-6
        s = np.where(down, self.mount_height / np.maximum(-d[:, 2], 1e-6), np.nan)
        p = d * s[:, None]
        p[:, 2] += self.mount_height
        return p, down

    def head_ground_points(self, u: np.ndarray, v: np.ndarray, person: float) -> tuple[np.ndarray, np.ndarray]:
        """Ground points [N, 3] under heads `person` m tall seen at pixels (u, v): the ray meets the
        plane z = person, then drops to z = 0; and which rays meet it in front [N] (none when the
        camera is within `MIN_HEAD_DROP` of head height: the plane is then nearly edge-on)."""
        d = self.rays(np.atleast_1d(u), np.atleast_1d(v))
        drop = person - self.mount_height
        s = np.where(np.abs(d[:, 2]) > 1e-6, drop / np.where(np.abs(d[:, 2]) > 1e-6, d[:, 2], 1.0), -1.0)
        ok = (s > 0) & (abs(drop) >= MIN_HEAD_DROP)
        p = d * np.where(ok, s, np.nan)[:, None]
        p[:, 2] = 0.0
        return p, ok

    def project(self, points: np.ndarray) -> np.ndarray:
        """[N, 2] pixels of vehicle-frame points [N, 3]."""
        p = (np.asarray(points, float) - [0.0, 0.0, self.mount_height]) @ self.rotation()
        x = np.maximum(p[:, 0], 1e-6)
        return np.stack([self.cx - self.fx * p[:, 1] / x, self.cy - self.fy * p[:, 2] / x], axis=1)


def intrinsics(width: int, height: int, fov: float | None, given: str | None) -> tuple[float, float, float, float]:
    """(fx, fy, cx, cy) from `--intrinsics fx,fy,cx,cy` or the horizontal field of view (degrees)."""
    if given is not None:
        try:
            fx, fy, cx, cy = (float(v) for v in given.split(","))
        except ValueError:
            raise UsageError(f"--intrinsics {given!r}: expected four numbers fx,fy,cx,cy (pixels)") from None
        if not (fx > 0 and fy > 0 and np.isfinite([fx, fy, cx, cy]).all()):
            raise UsageError(f"--intrinsics {given!r}: focal lengths must be positive")
        return fx, fy, cx, cy
    deg = DEFAULT_FOV if fov is None else float(fov)
    if not FOV_RANGE[0] <= deg <= FOV_RANGE[1]:
        raise UsageError(f"--fov {deg:g}: expected a horizontal field of view of {FOV_RANGE[0]:g}-{FOV_RANGE[1]:g} degrees")
    f = (width / 2.0) / np.tan(np.radians(deg) / 2.0)
    return f, f, width / 2.0, height / 2.0


@dataclass(frozen=True)
class MountEstimate:
    height: float  # m
    pitch: float  # rad
    height_spread: float  # m: half the 16-84 % range over resampled track sets
    pitch_spread: float  # rad
    samples: int  # person boxes used

    def describe(self) -> str:
        return (f"camera height {self.height:.2f} m +- {self.height_spread:.2f}, pitch {np.degrees(self.pitch):.1f} "
                f"+- {np.degrees(self.pitch_spread):.1f} deg (from {self.samples} person boxes, people assumed "
                f"{PERSON_HEIGHT:.2f} m tall)")


def _residuals(params: np.ndarray, cam: Camera, foot: np.ndarray, top: np.ndarray, person: float) -> np.ndarray:
    h, pitch = params
    c = Camera(cam.fx, cam.fy, cam.cx, cam.cy, cam.width, cam.height, h, pitch)
    ground, ok = c.ground_points(foot[:, 0], foot[:, 1])
    head = ground + [0.0, 0.0, person]
    pred = c.project(np.where(ok[:, None], head, [1e3, 0.0, 0.0]))[:, 1]
    return np.where(ok, (pred - top) / cam.fy * 100.0, 10.0)


def estimate_mount(cam: Camera, foot: np.ndarray, top: np.ndarray, groups: np.ndarray,
                   person: float = PERSON_HEIGHT, seed: int = 0) -> MountEstimate:
    """Camera height and pitch such that people `person` m tall standing on the ground fit the boxes:
    foot pixels [N, 2] (bottom centre), box tops [N] (v). Robust (soft-L1) least squares; the spread
    by resampling whole tracks (`groups` [N] track index)."""
    foot, top, groups = np.asarray(foot, float), np.asarray(top, float), np.asarray(groups)
    if len(foot) < 5:
        raise InputError(f"too few person boxes ({len(foot)}) to estimate the camera height and pitch: "
                         "give --camera-height and --pitch")

    def fit(idx: np.ndarray) -> np.ndarray:
        res = least_squares(_residuals, x0=[DEFAULT_HEIGHT, 0.05], args=(cam, foot[idx], top[idx], person),
                            bounds=([0.2, -0.6], [30.0, 1.2]), loss="soft_l1", f_scale=0.5)
        return res.x

    best = fit(np.arange(len(foot)))
    rng = np.random.default_rng(seed)
    ids = np.unique(groups)
    draws = []
    for _ in range(20):
        pick = rng.choice(ids, size=len(ids), replace=True)
        idx = np.concatenate([np.flatnonzero(groups == g) for g in pick])
        draws.append(fit(idx))
    draws = np.array(draws)
    lo, hi = np.percentile(draws, 16, axis=0), np.percentile(draws, 84, axis=0)
    spread = (hi - lo) / 2
    return MountEstimate(float(best[0]), float(best[1]), float(spread[0]), float(spread[1]), len(foot))
