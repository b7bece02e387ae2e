"""Inspection artefacts: height map orientation and shading, PLY round trip through open3d."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import open3d as o3d

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.terrain.export import MIN_SIDE, height_image, write_mesh_ply


def _ramp_in_y(ny: int = 40, nx: int = 60) -> HeightGrid:
    heights = np.repeat(np.linspace(0.0, 1.0, ny)[:, None], nx, axis=1)
    observed = np.ones((ny, nx), bool)
    observed[:, : nx // 2] = False
    return HeightGrid((0.0, 0.0), 0.05, heights, observed)


def test_height_map_has_plus_y_up_and_darkens_unobserved_cells() -> None:
    img = height_image(_ramp_in_y(), max_side=2048).astype(float)
    assert max(img.shape[:2]) >= MIN_SIDE
    top, bottom = img[2, -3], img[-3, -3]  # observed column: viridis high = yellow (R+G), low = purple
    assert top[0] + top[1] > bottom[0] + bottom[1]
    assert img[2, 2].sum() < top.sum()  # same height, never observed: darker


def test_height_map_is_capped() -> None:
    grid = HeightGrid((0.0, 0.0), 0.05, np.zeros((300, 900)))
    assert height_image(grid, max_side=300).shape[:2] == (100, 300)


def test_ply_round_trip(tmp_path: Path) -> None:
    grid = _ramp_in_y(5, 7)
    path = write_mesh_ply(tmp_path / "terrain.ply", grid, stride=1)
    mesh = o3d.io.read_triangle_mesh(str(path))
    v = np.asarray(mesh.vertices)
    assert len(v) == 35 and len(mesh.triangles) == 2 * 4 * 6
    xs, ys = grid.cell_centres()
    assert np.allclose(np.sort(np.unique(v[:, 0])), xs) and np.allclose(np.sort(np.unique(v[:, 1])), ys)
    assert np.allclose(v[:, 2], grid.height_at(v[:, :2]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["terrain.ply"]  # no temporary left behind
