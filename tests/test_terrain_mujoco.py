"""The reconstructed terrain in MuJoCo: the heightfield matches HeightGrid.height_at, the humanoid stands on it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import build_humanoid, standing_qpos
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.terrain import scenes
from pacerplus.stages.terrain.accumulate import inside_boxes
from pacerplus.stages.terrain.build import terrain_from_points
from pacerplus.stages.terrain.settings import TerrainSettings

ANKLE_PITCH = [7 + 3 * (SKELETON.names.index(j) - 1) + 1 for j in ("L_Ankle", "R_Ankle")]


@pytest.fixture(scope="module", params=["curb", "slope"])
def grid(request: pytest.FixtureRequest) -> HeightGrid:
    s = TerrainSettings()
    scene = scenes.make_scene(request.param, seed=2)
    pts = scene.points[~inside_boxes(scene.points, scene.boxes, s.box_margin)]
    return terrain_from_points(pts, {f"p{i}": t for i, t in enumerate(scene.trajectories)}, s).grid


def _ray_heights(model: mujoco.MjModel, data: mujoco.MjData, xy: np.ndarray, top: float = 20.0) -> np.ndarray:
    geom = np.zeros(1, np.int32)
    out = []
    for x, y in xy:
        dist = mujoco.mj_ray(model, data, np.array([x, y, top]), np.array([0.0, 0.0, -1.0]), None, 1, -1, geom)
        assert dist >= 0, f"ray at ({x:.2f}, {y:.2f}) missed the heightfield"
        out.append(top - dist)
    return np.array(out)


def test_heightfield_surface_matches_height_at(grid: HeightGrid) -> None:
    model = build_humanoid(terrain=grid)
    data = mujoco.MjData(model)
    data.qpos[:3] = [1e3, 1e3, 50.0]  # the humanoid out of the rays' way
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    xs, ys = grid.cell_centres()
    iy, ix = rng.integers(0, len(ys) - 1, 150), rng.integers(0, len(xs) - 1, 150)
    # 1 mm off the exact sample: mj_ray straight through an hfield vertex can slip between its triangles.
    centres = np.column_stack([xs[ix], ys[iy]]) + [1e-3, 7e-4]
    assert np.abs(_ray_heights(model, data, centres) - grid.heights[iy, ix]).max() < 0.01
    # Between cell centres, away from steps (where bilinear and MuJoCo's triangles legitimately differ).
    x0, x1, y0, y1 = grid.extent
    xy = rng.uniform([x0 + 0.1, y0 + 0.1], [x1 - 0.1, y1 - 0.1], size=(300, 2))
    d = 0.5 * grid.cell
    local = np.stack([grid.height_at(xy + off) for off in ([-d, -d], [d, -d], [-d, d], [d, d])])
    smooth = np.ptp(local, axis=0) < 0.03
    assert smooth.sum() > 100
    err = np.abs(_ray_heights(model, data, xy[smooth]) - grid.height_at(xy[smooth]))
    assert err.max() < 0.01


def _stand(grid: HeightGrid, xy: tuple[float, float], seconds: float = 2.0) -> float:
    """Lowest pelvis height above the terrain while PD holds the rest pose (ankles pitched to the ground)."""
    model = build_humanoid(terrain=grid, timestep=1 / 120)
    data = mujoco.MjData(model)
    ground = float(grid.height_at(np.array(xy)))
    qpos = standing_qpos(xy, ground_z=ground + 0.02)
    slope_x = (grid.height_at(np.array([xy[0] + 0.1, xy[1]])) - grid.height_at(np.array([xy[0] - 0.1, xy[1]]))) / 0.2
    qpos[ANKLE_PITCH] = -np.arctan(float(slope_x))  # soles parallel to the ground (yaw 0: forward = +x)
    data.qpos[:] = qpos
    data.ctrl[:] = qpos[7:]
    lowest = np.inf
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
        lowest = min(lowest, data.qpos[2] - float(grid.height_at(data.qpos[:2])))
    return lowest


def test_humanoid_stands_on_the_reconstructed_terrain(grid: HeightGrid) -> None:
    # On the road, beside the filled hole under the pedestrian, on the kerb top just past the edge.
    for xy in ((0.0, 1.0), (-1.0, 0.0), (2.0, 1.5), (0.5, scenes.CURB_Y + 0.3)):
        assert _stand(grid, xy) > 0.8
