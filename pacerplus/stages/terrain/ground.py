"""Ground extraction: which LiDAR returns lie on the walkable ground surface.

Method (open3d + a morphological lower envelope), and why:

1. `voxel_down_sample` (open3d) evens out the density of the accumulated sweeps (the road next
   to the ego path gets orders of magnitude more returns than a sidewalk 20 m away), and
   `remove_statistical_outlier` drops isolated returns (multipath points below the ground,
   dust, spray) that would otherwise pull a cell down.
2. Local covariances (open3d `estimate_covariances`, hybrid radius/kNN search) and a tilt test
   keep only returns on near-horizontal surfaces: walls, poles, tree trunks, car flanks and the
   vertical face of a curb are rejected here whatever their height. Where the LiDAR is so sparse
   that a neighbourhood is a single scan line (no normal), the line must be near horizontal.
3. A lower envelope of what is left: the per-cell minimum height on a coarse grid, then a
   grey-scale morphological opening (scipy.ndimage) with a window wider than a car. The opening
   erases anything smaller than the window (a car roof or bonnet, a bench, the top of a pole or
   a bollard) and reproduces planes and ramps exactly. A return is ground if it lies no more
   than `max_height_above_envelope` above the envelope.

The envelope is only a classifier: heights come from the ground returns themselves, so a 15 cm
curb stays a step (both the road and the kerb top pass the envelope test; the curb face was
removed by the normal test), where a per-tile RANSAC plane would either tilt across the curb
(a ramp) or throw one of its sides away, and a smoothing surface fit (cloth simulation, splines)
rounds the edge off. Objects taller than `max_height_above_envelope` that are wider than the
window in both directions (a building's roof seen from the street) would pass; labelled objects
were already removed by their boxes before this step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d
from scipy import ndimage

from pacerplus.stages.terrain.settings import TerrainSettings


LINEAR_RATIO = 0.05  # a neighbourhood is a line when its second spread is under 5 % of its first


@dataclass(frozen=True)
class GroundStats:
    input_points: int
    after_voxel: int
    after_outliers: int
    horizontal: int
    ground: int


def _point_cloud(points: np.ndarray) -> o3d.geometry.PointCloud:
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.ascontiguousarray(points, dtype=np.float64)))


def downsample(points: np.ndarray, s: TerrainSettings) -> tuple[np.ndarray, int]:
    """Voxel-downsampled points without statistical outliers, and the count after the voxel step."""
    pcd = _point_cloud(points).voxel_down_sample(s.voxel_size)
    after_voxel = len(pcd.points)
    if after_voxel > s.outlier_neighbors:
        pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=s.outlier_neighbors, std_ratio=s.outlier_std_ratio)
    return np.asarray(pcd.points), after_voxel


def horizontal_mask(points: np.ndarray, s: TerrainSettings) -> np.ndarray:
    """[N] bool: the local surface is within `max_normal_tilt_deg` of horizontal.

    From each point's neighbourhood covariance (open3d, hybrid radius/kNN search): a planar
    neighbourhood passes if its normal (smallest axis) is near vertical; a linear one (a lone
    scan line where the LiDAR is sparse, second axis under `linear_ratio` of the first) has no
    normal, so it passes if the line itself is near horizontal (a curb face or a pole does not);
    a point with no neighbour in reach passes (the envelope and the foot heights decide).
    """
    if len(points) < 3:
        return np.zeros(len(points), dtype=bool)
    pcd = _point_cloud(points)
    pcd.estimate_covariances(o3d.geometry.KDTreeSearchParamHybrid(radius=s.normal_radius, max_nn=s.normal_max_neighbors))
    eigval, eigvec = np.linalg.eigh(np.asarray(pcd.covariances))  # ascending eigenvalues
    tilt = np.deg2rad(s.max_normal_tilt_deg)
    planar_ok = np.abs(eigvec[:, 2, 0]) >= np.cos(tilt)  # normal's z
    line_ok = np.abs(eigvec[:, 2, 2]) <= np.sin(tilt)  # main axis's z
    linear = eigval[:, 1] < LINEAR_RATIO * eigval[:, 2]
    # Fewer than 3 neighbours in reach: open3d returns the identity (a spread no neighbourhood of
    # radius r can have, > r^2); no shape at all, left to the envelope test.
    alone = (eigval[:, 2] <= 1e-12) | (eigval[:, 2] > s.normal_radius**2)
    return alone | np.where(linear, line_ok, planar_ok)


def lower_envelope(points: np.ndarray, cell: float, window: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Grey opening of the per-cell minimum height ([ny,nx]) and the grid's origin.

    Empty cells (LiDAR shadows behind cars, the area outside the corridor) are first given the
    lowest height within `window` of them, so that a car roof next to its own shadow is still
    narrower than the window and the opening removes it.
    """
    origin = (float(points[:, 0].min()), float(points[:, 1].min()))
    ix = ((points[:, 0] - origin[0]) / cell).astype(np.int64)
    iy = ((points[:, 1] - origin[1]) / cell).astype(np.int64)
    shape = (int(iy.max()) + 1, int(ix.max()) + 1)
    zmin = np.full(shape, np.inf)
    np.minimum.at(zmin, (iy, ix), points[:, 2])
    size = max(1, int(round(window / cell)) | 1)
    empty = ~np.isfinite(zmin)
    if empty.any():
        low = ndimage.grey_erosion(zmin, footprint=_disk(size), mode="nearest")
        zmin[empty] = low[empty]
        zmin[~np.isfinite(zmin)] = np.nan
        zmin[np.isnan(zmin)] = np.nanmin(zmin)
    opened = ndimage.grey_opening(zmin, size=(size, size), mode="nearest")
    return opened, origin


def _disk(size: int) -> np.ndarray:
    r = (size - 1) / 2
    yy, xx = np.mgrid[:size, :size] - r
    return (xx**2 + yy**2) <= r**2 + 1e-9


def ground_mask(points: np.ndarray, s: TerrainSettings) -> np.ndarray:
    """[N] bool over already horizontal points: at most `max_height_above_envelope` above the envelope."""
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    env, origin = lower_envelope(points, s.envelope_cell, s.envelope_window)
    ix = ((points[:, 0] - origin[0]) / s.envelope_cell).astype(np.int64)
    iy = ((points[:, 1] - origin[1]) / s.envelope_cell).astype(np.int64)
    above = points[:, 2] - env[iy, ix]
    return np.isfinite(above) & (above <= s.max_height_above_envelope)


def extract_ground(points: np.ndarray, s: TerrainSettings) -> tuple[np.ndarray, GroundStats]:
    """The ground returns [M,3] among accumulated world-frame returns [N,3], with counts per step."""
    if len(points) == 0:
        return np.zeros((0, 3)), GroundStats(0, 0, 0, 0, 0)
    down, after_voxel = downsample(points, s)
    flat = down[horizontal_mask(down, s)]
    ground = flat[ground_mask(flat, s)]
    return ground, GroundStats(len(points), after_voxel, len(down), len(flat), len(ground))
