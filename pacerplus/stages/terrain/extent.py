"""The terrain grid's size, checked before anything is allocated (a box 1e15 m off must not ask
for petabytes): the grid covers every pedestrian path plus a border, at `cell_size`."""

from __future__ import annotations

import numpy as np

from pacerplus.core.errors import InputError


def grid_cells(paths: dict[str, np.ndarray], pad: float, cell: float) -> tuple[int, int]:
    """(nx, ny) of a grid over the xy of every path plus `pad` (m) on each side."""
    xy = np.concatenate([np.asarray(p, float)[:, :2] for p in paths.values()])
    span = xy.max(axis=0) - xy.min(axis=0) + 2 * pad
    nx, ny = np.ceil(span / cell) + 1
    return int(min(nx, 2**62)), int(min(ny, 2**62))


def check_grid_extent(paths: dict[str, np.ndarray], pad: float, cell: float, max_cells: int, source: str) -> None:
    """InputError naming the extent, the knob and the path farthest out, when the grid would hold
    more than `max_cells` cells."""
    nx, ny = grid_cells(paths, pad, cell)
    if nx * ny <= max_cells:
        return
    xy = np.concatenate([np.asarray(p, float)[:, :2] for p in paths.values()])
    centre = np.median(xy, axis=0)
    far = max(sorted(paths), key=lambda pid: float(np.abs(np.asarray(paths[pid], float)[:, :2] - centre).max()))
    p = np.asarray(paths[far], float)[:, :2]
    raise InputError(
        f"{source}: the pedestrians' paths need a terrain grid of {nx} x {ny} cells "
        f"({(nx - 1) * cell:.4g} m x {(ny - 1) * cell:.4g} m at terrain.cell_size={cell:g} m), more than "
        f"terrain.max_grid_cells={max_cells}; the path farthest out is pedestrian {far} "
        f"(x {p[:, 0].min():.4g}..{p[:, 0].max():.4g}, y {p[:, 1].min():.4g}..{p[:, 1].max():.4g} m): "
        f"an implausible box (see ingest.max_box_range / max_box_speed)? Else raise terrain.max_grid_cells "
        f"or restrict run.pedestrians")
