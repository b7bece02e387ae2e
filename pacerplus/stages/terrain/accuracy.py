"""Accuracy of a HeightGrid against a ground-truth one: cell errors and step (curb) heights."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.core.heightgrid import HeightGrid


@dataclass(frozen=True)
class Accuracy:
    mean_abs_error: float  # m, over observed cells inside the truth's area
    p95_abs_error: float  # m
    observed_cells: int
    curb_error: float | None  # m, mean |estimated step - true step| at true step edges with both probes observed
    curb_true_height: float | None  # m, mean true step height there
    curb_edges: int  # edges counted in curb_error
    curb_error_all: float | None  # m, the same over every true step edge on the grid, filled cells included
    curb_edges_all: int
    curb_error_paths: float | None = None  # m, over the edges a pedestrian path crosses
    curb_edges_paths: int = 0


def _inside(grid: HeightGrid, xy: np.ndarray, pad: float = 0.0) -> np.ndarray:
    x0, x1, y0, y1 = grid.extent
    return (xy[..., 0] >= x0 + pad) & (xy[..., 0] <= x1 - pad) & (xy[..., 1] >= y0 + pad) & (xy[..., 1] <= y1 - pad)


def cell_errors(estimate: HeightGrid, truth: HeightGrid, exclude_steps: float = 0.0) -> np.ndarray:
    """|estimate - truth| at the estimate's observed cell centres inside the truth's area.

    Cells within `exclude_steps` m of a true step edge are left out (a 5 cm cell straddling a
    curb has no single true height).
    """
    xs, ys = estimate.cell_centres()
    xy = np.stack(np.meshgrid(xs, ys), axis=-1)
    sel = _inside(truth, xy, pad=truth.cell)
    if estimate.observed is not None:
        sel &= estimate.observed
    if exclude_steps > 0:
        edges = step_edges(truth)
        if len(edges):
            from scipy.spatial import cKDTree

            d, _ = cKDTree(edges[:, :2]).query(xy[sel], k=1)
            keep = np.zeros_like(sel)
            keep[sel] = d > exclude_steps
            sel = keep
    return np.abs(estimate.height_at(xy[sel]) - truth.height_at(xy[sel]))


def step_edges(truth: HeightGrid, min_step: float = 0.05) -> np.ndarray:
    """[E,4] rows (x, y, nx, ny): midpoints between neighbouring truth cells whose heights jump
    by more than `min_step`, and the unit xy direction towards the higher side."""
    h = truth.heights
    xs, ys = truth.cell_centres()
    rows = []
    dx = h[:, 1:] - h[:, :-1]
    iy, ix = np.nonzero(np.abs(dx) > min_step)
    for a, b in zip(iy, ix):
        rows.append((0.5 * (xs[b] + xs[b + 1]), ys[a], np.sign(dx[a, b]), 0.0))
    dy = h[1:, :] - h[:-1, :]
    iy, ix = np.nonzero(np.abs(dy) > min_step)
    for a, b in zip(iy, ix):
        rows.append((xs[b], 0.5 * (ys[a] + ys[a + 1]), 0.0, np.sign(dy[a, b])))
    return np.array(rows, dtype=float).reshape(-1, 4)


def step_heights(grid: HeightGrid, edges: np.ndarray, offset: float) -> np.ndarray:
    """Height difference of `grid` between `offset` m on the high side and on the low side."""
    p, n = edges[:, :2], edges[:, 2:]
    return grid.height_at(p + offset * n) - grid.height_at(p - offset * n)


def observed_at(grid: HeightGrid, xy: np.ndarray) -> np.ndarray:
    """[...] bool: the cell holding each xy point is observed (all True without a flag)."""
    if grid.observed is None:
        return np.ones(xy.shape[:-1], dtype=bool)
    ny, nx = grid.shape
    ix = np.clip(np.floor((xy[..., 0] - grid.origin[0]) / grid.cell).astype(int), 0, nx - 1)
    iy = np.clip(np.floor((xy[..., 1] - grid.origin[1]) / grid.cell).astype(int), 0, ny - 1)
    return grid.observed[iy, ix]


def crossed_edges(edges: np.ndarray, paths: list[np.ndarray], radius: float) -> np.ndarray:
    """[E] bool: a path passes within `radius` of the edge with samples on both of its sides."""
    from scipy.spatial import cKDTree

    from pacerplus.stages.terrain.accumulate import trajectory_samples

    samples = trajectory_samples([np.asarray(q, float)[:, :2] for q in paths], spacing=0.02)
    tree = cKDTree(samples)
    out = np.zeros(len(edges), dtype=bool)
    for i, near in enumerate(tree.query_ball_point(edges[:, :2], radius)):
        if near:
            side = (samples[near] - edges[i, :2]) @ edges[i, 2:]
            out[i] = side.min() < -0.05 and side.max() > 0.05
    return out


def evaluate(
    estimate: HeightGrid,
    truth: HeightGrid,
    step_offset: float = 0.15,
    paths: list[np.ndarray] | None = None,
    path_radius: float = 0.5,
) -> Accuracy:
    """Mean / 95th percentile cell error on observed cells and the curb height error.

    The curb error probes `step_offset` m either side of every true step edge; `curb_error`
    keeps the edges whose two probes fall in observed cells, `curb_error_all` keeps them all,
    `curb_error_paths` those the pedestrians' `paths` ([T,2+]) cross, observed or not: the
    curbs they actually step on.
    """
    err = cell_errors(estimate, truth, exclude_steps=estimate.cell)
    edges = step_edges(truth)
    if len(edges):
        inside = _inside(estimate, edges[:, :2], pad=step_offset + estimate.cell) & _inside(
            truth, edges[:, :2], pad=step_offset + truth.cell
        )
        edges = edges[inside]
    curb = {"curb_error": None, "curb_true_height": None, "curb_edges": 0, "curb_error_all": None, "curb_edges_all": 0}
    if len(edges):
        p, n = edges[:, :2], edges[:, 2:]
        seen = observed_at(estimate, p + step_offset * n) & observed_at(estimate, p - step_offset * n)
        miss = np.abs(step_heights(estimate, edges, step_offset) - step_heights(truth, edges, step_offset))
        curb.update(curb_error_all=float(miss.mean()), curb_edges_all=int(len(edges)))
        if seen.any():
            curb.update(
                curb_error=float(miss[seen].mean()),
                curb_true_height=float(step_heights(truth, edges[seen], step_offset).mean()),
                curb_edges=int(seen.sum()),
            )
        if paths:
            crossing = crossed_edges(edges, paths, path_radius)
            if crossing.any():
                curb.update(curb_error_paths=float(miss[crossing].mean()), curb_edges_paths=int(crossing.sum()))
    return Accuracy(
        mean_abs_error=float(err.mean()) if err.size else float("nan"),
        p95_abs_error=float(np.percentile(err, 95)) if err.size else float("nan"),
        observed_cells=int(err.size),
        **curb,
    )
