"""Pedestrian foot heights as evidence where the LiDAR saw no ground (e.g. a curb behind a parked car).

A labelled pedestrian box stands on the ground, so its bottom is a (noisy) sample of the ground
height along the pedestrian's path. Where no LiDAR ground fell near a path sample, the sample's
height constrains the hole filling, so a curb the pedestrian steps onto in a LiDAR shadow stays
a step at the right place instead of a ramp across the whole shadow. The box bottoms are first
median-filtered in time (label jitter; a step survives a median) and shifted by their median
offset to the LiDAR ground where both are known (labels often sit a few cm above or below it).
Cells set this way are never marked observed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.signal import medfilt


@dataclass(frozen=True)
class FootConstraints:
    iy: np.ndarray  # [K] cell rows
    ix: np.ndarray  # [K] cell columns
    z: np.ndarray  # [K] ground height there (m)
    offsets: dict[str, float]  # per pedestrian: LiDAR ground minus box bottom (m), 0 if unknown


def foot_constraints(
    trajectories: dict[str, np.ndarray],
    heights: np.ndarray,
    observed: np.ndarray,
    origin: tuple[float, float],
    cell: float,
    clearance: float,
    kernel: int,
    min_overlap: int = 3,
) -> FootConstraints:
    """Cells (and heights) where the pedestrians' foot heights stand in for missing LiDAR ground.

    `trajectories` maps id -> [T,3] (xy + box bottom z); 2-column paths are ignored. Samples with
    an observed cell within `clearance` m are used only to calibrate the offset; the others
    become constraints.
    """
    ny, nx = observed.shape
    if observed.any():
        dist, (ny_idx, nx_idx) = ndimage.distance_transform_edt(~observed, return_indices=True)
        dist = dist * cell
    else:
        dist = np.full(observed.shape, np.inf)
        ny_idx = nx_idx = None
    rows, cols, zs, offsets = [], [], [], {}
    for pid, traj in sorted(trajectories.items()):
        traj = np.asarray(traj, dtype=float)
        if traj.ndim != 2 or traj.shape[1] < 3 or len(traj) == 0:
            continue
        k = max(1, int(kernel) | 1)
        z = medfilt(traj[:, 2], k) if len(traj) >= k else traj[:, 2].copy()
        ix = np.floor((traj[:, 0] - origin[0]) / cell).astype(int)
        iy = np.floor((traj[:, 1] - origin[1]) / cell).astype(int)
        ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny) & np.isfinite(z)
        ix, iy, z = ix[ok], iy[ok], z[ok]
        near = dist[iy, ix] <= clearance
        offset = 0.0
        if ny_idx is not None and near.sum() >= min_overlap:
            ground = heights[ny_idx[iy[near], ix[near]], nx_idx[iy[near], ix[near]]]
            offset = float(np.median(ground - z[near]))
        offsets[pid] = offset
        rows.append(iy[~near])
        cols.append(ix[~near])
        zs.append(z[~near] + offset)
    if not rows:
        return FootConstraints(np.zeros(0, int), np.zeros(0, int), np.zeros(0), offsets)
    iy, ix, z = np.concatenate(rows), np.concatenate(cols), np.concatenate(zs)
    # One value per cell: the median of the samples that fell in it.
    flat = iy * nx + ix
    order = np.lexsort((z, flat))
    flat, z = flat[order], z[order]
    uniq, start, count = np.unique(flat, return_index=True, return_counts=True)
    med = 0.5 * (z[start + (count - 1) // 2] + z[start + count // 2])
    return FootConstraints(uniq // nx, uniq % nx, med, offsets)
