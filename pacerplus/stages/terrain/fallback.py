"""No LiDAR: a flat ground at the height of the pedestrians' feet."""

from __future__ import annotations

import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.terrain.raster import grid_frame
from pacerplus.stages.terrain.settings import TerrainSettings


def feet_height(foot_z: dict[str, np.ndarray]) -> float:
    """Median height of the pedestrians' box bottoms over all their frames."""
    return float(np.median(np.concatenate([np.asarray(z, float) for z in foot_z.values()])))


def flat_terrain(paths: dict[str, np.ndarray], foot_z: dict[str, np.ndarray], s: TerrainSettings) -> HeightGrid:
    """A flat HeightGrid at the feet height, `fallback_size` m around the paths, no cell observed."""
    xy = np.concatenate([np.asarray(p, float)[:, :2] for p in paths.values()])
    origin, shape = grid_frame(xy, s.fallback_size, s.cell_size)
    return HeightGrid(
        origin=origin, cell=s.cell_size, heights=np.full(shape, feet_height(foot_z)), observed=np.zeros(shape, bool)
    )
