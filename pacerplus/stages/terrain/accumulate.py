"""Gather LiDAR returns in the world frame: drop labelled objects, keep a corridor around pedestrians.

Pure functions over numpy arrays: points are [N, 3] world-frame metres (after the segment's
origin shift), boxes are `Boxes` (centre, size = length/width/height, heading about +z).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class Boxes:
    """Oriented 3D boxes: centre [B,3], size [B,3] (length along heading, width, height), heading [B]."""

    centre: np.ndarray
    size: np.ndarray
    heading: np.ndarray

    @classmethod
    def empty(cls) -> "Boxes":
        return cls(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))

    def __len__(self) -> int:
        return int(self.centre.shape[0])


@dataclass(frozen=True)
class LidarSweep:
    """One frame's returns in the world frame and the labelled boxes of that frame (world frame)."""

    points: np.ndarray  # [N, 3] world (origin-shifted)
    sensor_xyz: np.ndarray  # [3] world position of the vehicle at that frame
    boxes: Boxes
    timestamp_micros: int = -1  # the frame's timestamp (-1 = unknown)


def to_world(points_vehicle: np.ndarray, world_from_vehicle: np.ndarray, origin_shift: np.ndarray) -> np.ndarray:
    """Vehicle-frame points [N,3] -> world frame minus the segment's origin shift."""
    rot = world_from_vehicle[:3, :3]
    trans = world_from_vehicle[:3, 3] - np.asarray(origin_shift, dtype=float)
    return points_vehicle @ rot.T + trans


def inside_boxes(points: np.ndarray, boxes: Boxes, margin: float) -> np.ndarray:
    """[N] bool: the point lies inside at least one box grown by `margin` on every side."""
    inside = np.zeros(len(points), dtype=bool)
    if len(boxes) == 0 or len(points) == 0:
        return inside
    tree = cKDTree(points[:, :2])
    half = boxes.size / 2.0 + margin
    radii = np.hypot(half[:, 0], half[:, 1])
    for b in range(len(boxes)):
        idx = np.asarray(tree.query_ball_point(boxes.centre[b, :2], radii[b]), dtype=np.int64)
        if idx.size == 0:
            continue
        local = Rotation.from_euler("z", -boxes.heading[b]).apply(points[idx] - boxes.centre[b])
        hit = np.all(np.abs(local) <= half[b], axis=1)
        inside[idx[hit]] = True
    return inside


def trajectory_samples(trajectories: Iterable[np.ndarray], spacing: float) -> np.ndarray:
    """Points [M,D] along each trajectory polyline ([T,D], D = 2 (xy) or 3 (xy + foot z)), at most
    `spacing` apart in xy; every column is interpolated linearly."""
    out = []
    for traj in trajectories:
        traj = np.asarray(traj, dtype=float)
        if len(traj) == 0:
            continue
        out.append(traj[:1])
        for a, b in zip(traj[:-1], traj[1:]):
            n = int(np.ceil(np.linalg.norm(b[:2] - a[:2]) / spacing))
            if n > 0:
                t = (np.arange(1, n + 1) / n)[:, None]
                out.append(a + t * (b - a))
    return np.concatenate(out) if out else np.zeros((0, 2))


def near_feet(points: np.ndarray, feet: np.ndarray, max_dz: float) -> np.ndarray:
    """[N] bool: within `max_dz` (m, vertically) of the foot height of the nearest (xy) path sample.

    A pedestrian's box bottom is on the ground, so walkable ground near its path cannot be far
    above or below it: this rejects building faces, canopies and multipath returns wherever the
    LiDAR is too sparse for normals and the envelope to decide.
    """
    if len(points) == 0 or len(feet) == 0:
        return np.ones(len(points), dtype=bool)
    _, idx = cKDTree(feet[:, :2]).query(points[:, :2], k=1)
    return np.abs(points[:, 2] - feet[idx, 2]) <= max_dz


def in_corridor(points_xy: np.ndarray, samples_xy: np.ndarray, radius: float) -> np.ndarray:
    """[N] bool: within `radius` (xy) of a trajectory sample (samples denser than radius/4)."""
    out = np.zeros(len(points_xy), dtype=bool)
    if len(samples_xy) == 0:
        return out
    lo, hi = samples_xy[:, :2].min(axis=0) - radius, samples_xy[:, :2].max(axis=0) + radius
    box = np.flatnonzero(np.all((points_xy >= lo) & (points_xy <= hi), axis=1))  # cheap crop first
    dist, _ = cKDTree(samples_xy[:, :2]).query(points_xy[box], k=1, distance_upper_bound=radius)
    out[box] = np.isfinite(dist)
    return out


@dataclass(frozen=True)
class AccumulationStats:
    frames: int
    returns: int
    in_corridor: int
    in_boxes: int
    kept: int


def accumulate(
    sweeps: Iterable[LidarSweep],
    corridor_xy: np.ndarray,
    corridor_radius: float,
    box_margin: float,
    max_range: float,
) -> tuple[np.ndarray, AccumulationStats]:
    """All sweeps' returns inside the corridor, within range, outside their frame's boxes."""
    kept, frames, returns, n_corr, n_box = [], 0, 0, 0, 0
    for sweep in sweeps:
        frames += 1
        pts = np.asarray(sweep.points, dtype=float)
        returns += len(pts)
        near = np.linalg.norm(pts[:, :2] - sweep.sensor_xyz[:2], axis=1) <= max_range
        pts = pts[near & in_corridor(pts[:, :2], corridor_xy, corridor_radius)]
        n_corr += len(pts)
        boxed = inside_boxes(pts, sweep.boxes, box_margin)
        n_box += int(boxed.sum())
        kept.append(pts[~boxed])
    points = np.concatenate(kept) if kept else np.zeros((0, 3))
    stats = AccumulationStats(frames, returns, n_corr, n_box, len(points))
    return points, stats
