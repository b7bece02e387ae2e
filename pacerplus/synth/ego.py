"""The ego vehicle's drive: a piecewise-linear speed profile along +x, world_from_vehicle per time."""

from __future__ import annotations

import numpy as np

from pacerplus.core.errors import InputError
from pacerplus.synth.spec import EgoSpec

MAX_SPEED = 15.0


def speed_at(ego: EgoSpec, t: np.ndarray) -> np.ndarray:
    times = np.array([p[0] for p in ego.speeds], float)
    speeds = np.array([p[1] for p in ego.speeds], float)
    if np.any(speeds < 0) or np.any(speeds > MAX_SPEED):
        raise InputError(f"ego speeds {speeds.tolist()}: expected 0..{MAX_SPEED} m/s")
    return np.interp(t, times, speeds)


def distance_at(ego: EgoSpec, t: np.ndarray, dt: float = 1e-3) -> np.ndarray:
    """Distance driven since t = 0 (trapezoidal integral of the speed profile on a fine grid)."""
    t = np.asarray(t, float)
    grid = np.arange(0.0, float(np.max(t)) + 2 * dt, dt)
    v = speed_at(ego, grid)
    s = np.concatenate([[0.0], np.cumsum((v[1:] + v[:-1]) * 0.5 * dt)])
    return np.interp(t, grid, s)


def world_from_vehicle(ego: EgoSpec, t: np.ndarray, ground_z: float = 0.0) -> np.ndarray:
    """[N, 4, 4] poses at times t: heading +x, origin on the ground at the rear axle."""
    t = np.atleast_1d(np.asarray(t, float))
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 0, 3] = ego.x0 + distance_at(ego, t)
    poses[:, 1, 3] = ego.lane_y
    poses[:, 2, 3] = ground_z
    return poses


def velocity_world(ego: EgoSpec, t: np.ndarray) -> np.ndarray:
    """[N, 3] world-frame velocity."""
    t = np.atleast_1d(np.asarray(t, float))
    v = np.zeros((len(t), 3))
    v[:, 0] = speed_at(ego, t)
    return v
