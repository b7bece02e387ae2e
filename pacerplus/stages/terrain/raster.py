"""Ground returns -> HeightGrid: per-cell median height, an observed flag, hole filling."""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np
from scipy import ndimage
from scipy.interpolate import griddata

from pacerplus.core.heightgrid import HeightGrid


def corridor_region(
    samples_xy: np.ndarray, origin: tuple[float, float], shape: tuple[int, int], cell: float, radius: float
) -> np.ndarray:
    """[ny,nx] bool: cells whose centre lies within about `radius` of a path sample (distance transform)."""
    ny, nx = shape
    ix = np.clip(np.floor((samples_xy[:, 0] - origin[0]) / cell).astype(int), 0, nx - 1)
    iy = np.clip(np.floor((samples_xy[:, 1] - origin[1]) / cell).astype(int), 0, ny - 1)
    off_path = np.ones(shape, dtype=bool)
    off_path[iy, ix] = False
    return ndimage.distance_transform_edt(off_path) * cell <= radius + cell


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


_NEIGHBOURS = np.array([(dy, dx) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if dy or dx])


def _neighbour_values(h: np.ndarray, iy: np.ndarray, ix: np.ndarray) -> np.ndarray:
    """[8, M] heights of the 8 neighbours of cells (iy, ix); NaN beyond the border or unknown."""
    ny, nx = h.shape
    y = iy[None, :] + _NEIGHBOURS[:, :1]
    x = ix[None, :] + _NEIGHBOURS[:, 1:]
    inside = (y >= 0) & (y < ny) & (x >= 0) & (x < nx)
    vals = np.full(y.shape, np.nan)
    vals[inside] = h[y[inside], x[inside]]
    return vals


def denoise_observed(heights: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Observed cells replaced by a median over themselves (weight 3) and their observed 8-neighbours.

    A 3 x 3 median keeps straight steps (a cell keeps its side of a curb) while averaging out the
    range noise of the one or two returns a 5 cm cell usually holds.
    """
    out = heights.copy()
    iy, ix = np.nonzero(observed)
    if iy.size == 0:
        return out
    masked = np.where(observed, heights, np.nan)
    centre = masked[iy, ix][None, :]
    # The cell's own value counts three times: a neighbourhood split by a step keeps the cell's side.
    vals = np.vstack([centre, centre, centre, _neighbour_values(masked, iy, ix)])
    # An observed value, never the mean of two (which would put a cell beside a curb mid-step).
    out[iy, ix] = np.nanquantile(vals, 0.5, axis=0, method="nearest")
    return out


def grow_median(
    heights: np.ndarray, known: np.ndarray, iterations: int, min_spread: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Fill unknown cells from their known 8-neighbours, `iterations` rings deep.

    Where those neighbours span more than `min_spread` m (a step runs through them) and at least
    3 are known: their median (the lower one on a tie), so a missing cell beside a curb takes one
    side's height and the step stays a step. Elsewhere (smooth ground): the mean of the midpoints
    of the opposite neighbour pairs that are both known, which is exact on planes and ramps
    (a median is not: it is biased on a ramp). Cells with neither are left unknown.
    """
    h = np.where(known, heights, np.nan)
    known = known.copy()
    frontier = ~known & ndimage.binary_dilation(known, structure=np.ones((3, 3), bool))
    for _ in range(max(0, iterations)):
        iy, ix = np.nonzero(frontier)
        if iy.size == 0:
            break
        vals = _neighbour_values(h, iy, ix)
        finite = np.isfinite(vals)
        lo = np.where(finite, vals, np.inf).min(axis=0)
        hi = np.where(finite, vals, -np.inf).max(axis=0)
        stepped = (finite.sum(axis=0) >= 3) & (hi - lo > min_spread)
        pairs = finite & finite[::-1]  # neighbour k and its opposite 7 - k both known
        n_pairs = pairs.sum(axis=0)
        smooth = ~stepped & (n_pairs > 0) & (hi - lo <= min_spread)
        grow = stepped | smooth
        if not grow.any():
            break
        value = np.full(iy.size, np.nan)
        if stepped.any():
            value[stepped] = np.nanquantile(vals[:, stepped], 0.5, axis=0, method="lower")
        if smooth.any():
            mids = np.where(pairs, 0.5 * (vals + vals[::-1]), 0.0)
            value[smooth] = mids[:, smooth].sum(axis=0) / n_pairs[smooth]
        gy, gx = iy[grow], ix[grow]
        h[gy, gx] = value[grow]
        known[gy, gx] = True
        # Next frontier: unknown neighbours of the cells just grown (and the cells that did not grow).
        new = np.zeros_like(known)
        new[gy, gx] = True
        frontier = (frontier | ndimage.binary_dilation(new, structure=np.ones((3, 3), bool))) & ~known
    return h, known


def fill_holes(
    heights: np.ndarray,
    observed: np.ndarray,
    grow_iterations: int,
    step: float = 0.05,
    region: np.ndarray | None = None,
) -> np.ndarray:
    """Heights with unobserved cells filled; observed cells are returned unchanged.

    Gaps beside a step (neighbours differing by more than `step` m), up to `grow_iterations`
    cells from observed ones, take the median of their neighbours (the step stays sharp); other
    gaps and larger holes (under a parked car) inside `region` (default: everywhere; the stage
    passes the pedestrians' corridor) are interpolated linearly over a Delaunay triangulation of
    the holes' rims (scipy, exact on planes and ramps); everything else takes the nearest height.
    """
    if not observed.any():
        raise ValueError("no observed cell to fill from")
    region = np.ones_like(observed) if region is None else region
    h, known = grow_median(heights, observed, grow_iterations, min_spread=step)
    if known.all():
        return h
    holes = ~known & region
    if holes.any():
        near_holes = ndimage.binary_dilation(holes, structure=np.ones((3, 3), bool))
        rim = known & near_holes
        rim_idx = np.argwhere(rim)
        hole_idx = np.argwhere(holes)
        if len(rim_idx) >= 3 and np.linalg.matrix_rank(rim_idx - rim_idx.mean(axis=0)) == 2:
            h[holes] = griddata(rim_idx.astype(float), h[rim], hole_idx.astype(float), method="linear")
    missing = ~np.isfinite(h)
    if missing.any():
        _, (iy, ix) = ndimage.distance_transform_edt(missing, return_indices=True)
        h = h[iy, ix]
    return h


def smooth_heights(heights: np.ndarray, sigma_height: float, sigma_space_cells: float) -> np.ndarray:
    """Edge-preserving bilateral smoothing (OpenCV): mm-level roughness goes, steps stay.

    Neighbours weigh by distance (`sigma_space_cells`) and by height difference (`sigma_height`
    m), so the two sides of a 15 cm curb (5 sigma apart at 3 cm) barely mix.
    """
    if sigma_height <= 0 or sigma_space_cells <= 0:
        return heights
    ref = float(np.median(heights))
    diameter = int(2 * np.ceil(2 * sigma_space_cells) + 1)
    out = cv2.bilateralFilter((heights - ref).astype(np.float32), diameter, float(sigma_height), float(sigma_space_cells))
    return out.astype(np.float64) + ref


def rasterise(
    ground: np.ndarray,
    origin: tuple[float, float],
    shape: tuple[int, int],
    cell: float,
    min_points: int,
    fill_radius: float,
    region: np.ndarray | None = None,
    constrain: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None,
    denoise: bool = False,
    smooth: tuple[float, float] = (0.0, 0.0),
) -> HeightGrid:
    """A HeightGrid from ground returns: observed where a cell holds >= `min_points` returns.

    `region` [ny,nx] bool marks the cells worth interpolating (see `fill_holes`); `constrain`,
    given (median heights, observed), returns extra known cells (iy, ix, z) for the filling
    (they stay unobserved); `denoise` applies `denoise_observed` first; `smooth` = (sigma_height
    m, sigma_space m) applies `smooth_heights` last.
    """
    med, counts = cell_medians(ground, origin, shape, cell)
    observed = counts >= max(1, min_points)
    base = np.where(observed, med, 0.0)
    if denoise:
        base = denoise_observed(base, observed)
    known = observed.copy()
    if constrain is not None:
        iy, ix, z = constrain(base, observed)
        free = ~observed[iy, ix]
        base[iy[free], ix[free]] = z[free]
        known[iy[free], ix[free]] = True
    if not known.any():
        raise ValueError("no ground return inside the grid")
    heights = fill_holes(base, known, int(round(fill_radius / cell)), region=region)
    heights = smooth_heights(heights, smooth[0], smooth[1] / cell)
    return HeightGrid(origin=origin, cell=cell, heights=heights, observed=observed)
