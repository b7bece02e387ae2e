"""The terrain stage's core: accumulated returns + pedestrian paths -> HeightGrid (no file I/O)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.terrain.accumulate import in_corridor, near_feet, trajectory_samples
from pacerplus.stages.terrain.footprior import FootConstraints, foot_constraints
from pacerplus.stages.terrain.ground import GroundStats, extract_ground
from pacerplus.stages.terrain.raster import corridor_region, grid_frame, rasterise
from pacerplus.stages.terrain.settings import TerrainSettings


@dataclass(frozen=True)
class TerrainResult:
    grid: HeightGrid
    ground_points: np.ndarray  # [M,3] returns classified as ground
    ground_stats: GroundStats
    ground_points_per_pedestrian: dict[str, int]
    foot_prior_cells: int = 0  # cells whose height came from pedestrian foot heights (unobserved)
    foot_offsets: dict[str, float] | None = None  # LiDAR ground minus box bottom, per pedestrian

    def summary(self) -> dict[str, Any]:
        obs = self.grid.observed
        return {
            "ground": asdict(self.ground_stats),
            "observed_fraction": float(obs.mean()) if obs is not None else 1.0,
            "ground_points_per_pedestrian": dict(self.ground_points_per_pedestrian),
            "foot_prior_cells": int(self.foot_prior_cells),
            "foot_offsets": dict(self.foot_offsets or {}),
        }


def corridor_samples(trajectories: dict[str, np.ndarray], s: TerrainSettings, with_feet: bool = False) -> np.ndarray:
    """Samples along the pedestrians' paths, dense enough for the corridor test: xy [M,2] of
    every path, or (`with_feet`) xy + foot height [M,3] of the paths that carry one."""
    spacing = min(s.corridor_radius, s.pedestrian_check_radius) / 4
    if with_feet:
        return trajectory_samples([t for t in trajectories.values() if np.shape(t)[1] >= 3], spacing).reshape(-1, 3)
    return trajectory_samples([np.asarray(t, float)[:, :2] for t in trajectories.values()], spacing)


def ground_near_pedestrians(ground: np.ndarray, trajectories: dict[str, np.ndarray], radius: float) -> dict[str, int]:
    """Per pedestrian: ground returns within `radius` (xy) of its path."""
    tree = cKDTree(ground[:, :2]) if len(ground) else None
    counts = {}
    for ped, traj in sorted(trajectories.items()):
        samples = trajectory_samples([traj], spacing=radius / 4)
        if tree is None or len(samples) == 0:
            counts[ped] = 0
            continue
        near = tree.query_ball_point(samples[:, :2], radius)
        counts[ped] = len(set().union(*map(set, near)))
    return counts


def check_pedestrians_have_ground(counts: dict[str, int], minimum: int, source: str) -> None:
    """Raise InputError naming every pedestrian with fewer than `minimum` ground returns nearby."""
    bare = [f"{ped} ({n})" for ped, n in counts.items() if n < minimum]
    if bare:
        raise InputError(
            f"{source}: no LiDAR ground around pedestrian(s) {', '.join(bare)}: expected at least "
            f"{minimum} ground returns within terrain.pedestrian_check_radius of each path "
            "(is the pedestrian outside the LiDAR's range, or the lidar component incomplete?)"
        )


def terrain_from_points(
    points: np.ndarray, trajectories: dict[str, np.ndarray], s: TerrainSettings, source: str = "lidar"
) -> TerrainResult:
    """HeightGrid over the pedestrians' corridor from accumulated world returns [N,3].

    `points` are already outside the labelled boxes; `trajectories` maps pedestrian id -> path
    [T,2] (xy) or [T,3] (xy + foot height: then returns farther than `max_height_from_feet` from
    the nearest foot height are dropped first) in the same world frame. Raises InputError if a
    pedestrian has no ground around it.
    """
    if not trajectories:
        raise InputError(f"{source}: no pedestrian trajectories to build terrain around")
    samples = corridor_samples(trajectories, s)
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    pts = pts[in_corridor(pts[:, :2], samples, s.corridor_radius)]
    feet = corridor_samples(trajectories, s, with_feet=True)
    if len(feet) and s.max_height_from_feet > 0:
        pts = pts[near_feet(pts, feet, s.max_height_from_feet)]
    ground, gstats = extract_ground(pts, s)
    counts = ground_near_pedestrians(ground, trajectories, s.pedestrian_check_radius)
    check_pedestrians_have_ground(counts, s.min_ground_points_per_pedestrian, source)
    origin, shape = grid_frame(samples[:, :2], s.corridor_radius + s.grid_margin, s.cell_size)
    region = corridor_region(samples[:, :2], origin, shape, s.cell_size, s.corridor_radius)
    found: dict[str, FootConstraints] = {}

    def constrain(heights: np.ndarray, observed: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        fc = foot_constraints(trajectories, heights, observed, origin, s.cell_size, s.foot_prior_clearance,
                              s.foot_prior_median)
        found["constraints"] = fc
        return fc.iy, fc.ix, fc.z

    grid = rasterise(ground, origin, shape, s.cell_size, s.min_points_per_cell, s.fill_radius, region,
                     constrain if s.foot_prior else None, s.denoise, (s.smooth_sigma_height, s.smooth_sigma_space))
    fc = found.get("constraints")
    return TerrainResult(grid, ground, gstats, counts, len(fc.z) if fc else 0, dict(fc.offsets) if fc else {})
