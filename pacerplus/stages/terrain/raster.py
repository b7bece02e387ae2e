"""Ground returns -> HeightGrid: per-cell median height, an observed flag, hole filling."""

from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.interpolate import griddata

from pacerplus.pipeline.heightgrid import HeightGrid


def grid_frame(xy: np.ndarray, pad: float, cell: float) -> tuple[tuple[float, float], tuple[int, int]]:
    """Origin (snapped to whole cells) and (ny, nx) of a grid covering `xy` [N,2] plus `pad`."""
    lo = np.floor((xy.min(axis=0) - pad) / cell) * cell
    hi = np.ceil((xy.max(axis=0) + pad) / cell) * cell
    nx, ny = (np.round((hi - lo) / cell).astype(int) + 0).clip(min=2)
    return (float(lo[0]), float(lo[1])), (int(ny), int(nx))


def cell_medians(
    points: np.ndarray, origin: tuple[float, float], shape: tuple[int, int], cell: float
) -> tuple[np.ndarray, np.ndarray]:
    """Median height [ny,nx] (NaN where empty) and point count [ny,nx] per cell."""
    ny, nx = shape
    ix = np.floor((points[:, 0] - origin[0]) / cell).astype(np.int64)
    iy = np.floor((points[:, 1] - origin[1]) / cell).astype(np.int64)
    ok = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
    flat = iy[ok] * nx + ix[ok]
    z = points[ok, 2]
    order = np.lexsort((z, flat))
    flat, z = flat[order], z[order]
    counts = np.bincount(flat, minlength=ny * nx)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    has = counts > 0
    lo = starts[has] + (counts[has] - 1) // 2
    hi = starts[has] + counts[has] // 2
    med = np.full(ny * nx, np.nan)
    med[has] = 0.5 * (z[lo] + z[hi])
    return med.reshape(shape), counts.reshape(shape)


def grow_median(
    heights: np.ndarray, known: np.ndarray, iterations: int, min_spread: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Fill unknown cells by the median of their known 8-neighbours (at least 3), `iterations` times.

    Only where those neighbours span more than `min_spread` m (a step runs through them): a
    median keeps a step a step, a missing cell beside a curb takes one side's height. On smooth
    ground a median is biased on a ramp, so those cells are left to `fill_holes`'s linear step.
    """
    h = np.where(known, heights, np.nan)
    known = known.copy()
    ny, nx = h.shape
    for _ in range(max(0, iterations)):
        if known.all():
            break
        pad = np.pad(h, 1, constant_values=np.nan)
        shifts = np.stack(
            [pad[1 + dy : 1 + dy + ny, 1 + dx : 1 + dx + nx] for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx]
        )
        count = np.sum(np.isfinite(shifts), axis=0)
        grow = ~known & (count >= 3)
        if grow.any() and min_spread > 0:
            spread = np.zeros_like(h)
            sub = shifts[:, grow]
            spread[grow] = np.nanmax(sub, axis=0) - np.nanmin(sub, axis=0)
            grow &= spread > min_spread
        if not grow.any():
            break
        med = np.full_like(h, np.nan)
        med[grow] = np.nanquantile(shifts[:, grow], 0.5, axis=0, method="lower")
        h[grow] = med[grow]
        known |= grow
    return h, known


def fill_holes(
    heights: np.ndarray, observed: np.ndarray, grow_iterations: int, step: float = 0.05
) -> np.ndarray:
    """Heights with unobserved cells filled; observed cells are returned unchanged.

    Gaps beside a step (neighbours differing by more than `step` m), up to `grow_iterations`
    cells from observed ones, take the median of their neighbours (the step stays sharp); other
    gaps and larger holes (under a parked car) are interpolated linearly
    over a Delaunay triangulation of the holes' rims (scipy, exact on planes and ramps); what
    lies outside every rim's hull takes the nearest known height.
    """
    if not observed.any():
        raise ValueError("no observed cell to fill from")
    h, known = grow_median(heights, observed, grow_iterations, min_spread=step)
    if known.all():
        return h
    rim = known & ndimage.binary_dilation(~known, structure=np.ones((3, 3), bool))
    rim_idx = np.argwhere(rim)
    hole_idx = np.argwhere(~known)
    values = np.full(len(hole_idx), np.nan)
    if len(rim_idx) >= 3 and np.linalg.matrix_rank(rim_idx - rim_idx.mean(axis=0)) == 2:
        values = griddata(rim_idx.astype(float), h[rim], hole_idx.astype(float), method="linear")
    h[~known] = values
    missing = ~np.isfinite(h)
    if missing.any():
        _, (iy, ix) = ndimage.distance_transform_edt(missing, return_indices=True)
        h = h[iy, ix]
    return h


def rasterise(
    ground: np.ndarray,
    origin: tuple[float, float],
    shape: tuple[int, int],
    cell: float,
    min_points: int,
    fill_radius: float,
) -> HeightGrid:
    """A HeightGrid from ground returns: observed where a cell holds >= `min_points` returns."""
    med, counts = cell_medians(ground, origin, shape, cell)
    observed = counts >= max(1, min_points)
    heights = fill_holes(np.where(observed, med, 0.0), observed, int(round(fill_radius / cell)))
    return HeightGrid(origin=origin, cell=cell, heights=heights, observed=observed)
