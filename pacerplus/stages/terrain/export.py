"""Inspection artefacts of a HeightGrid: a colour height map (PNG) and a triangle mesh (PLY)."""

from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import open3d as o3d
from matplotlib import colormaps

from pacerplus.core.artefacts import write_bytes, write_png
from pacerplus.core.heightgrid import HeightGrid

COLORMAP = "viridis"
UNOBSERVED_SHADE = 0.55  # filled (never observed) cells are drawn this much darker
MIN_SIDE = 600  # px: small grids are enlarged to at least this long side


def height_colours(grid: HeightGrid) -> np.ndarray:
    """[ny,nx,3] float RGB in [0,1]: heights through the colormap, unobserved cells darkened."""
    h = grid.heights
    lo, hi = float(h.min()), float(h.max())
    norm = (h - lo) / max(hi - lo, 1e-6)
    rgb = colormaps[COLORMAP](norm)[..., :3]
    if grid.observed is not None:
        rgb = np.where(grid.observed[..., None], rgb, rgb * UNOBSERVED_SHADE)
    return rgb


def height_image(grid: HeightGrid, max_side: int) -> np.ndarray:
    """RGB uint8 height map, +y up (image row 0 = the grid's last row), at most `max_side` px a side.

    Small grids are blown up by a whole factor (nearest) to at least MIN_SIDE px, so cells stay visible.
    """
    img = np.round(height_colours(grid)[::-1] * 255).astype(np.uint8)
    longest = max(img.shape[:2])
    if longest > max_side:
        scale = max_side / longest
        size = (max(1, int(img.shape[1] * scale)), max(1, int(img.shape[0] * scale)))
        img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
    elif longest < MIN_SIDE:
        factor = min(-(-MIN_SIDE // longest), max_side // longest)
        img = np.repeat(np.repeat(img, factor, axis=0), factor, axis=1)
    return img


def write_height_png(path: Path, grid: HeightGrid, max_side: int) -> Path:
    return write_png(path, height_image(grid, max_side))


def grid_mesh(grid: HeightGrid, stride: int = 1) -> o3d.geometry.TriangleMesh:
    """A triangle mesh through the cell centres (every `stride`-th), coloured like the PNG."""
    xs, ys = grid.cell_centres()
    iy = np.arange(0, len(ys), stride)
    ix = np.arange(0, len(xs), stride)
    xx, yy = np.meshgrid(xs[ix], ys[iy])
    zz = grid.heights[np.ix_(iy, ix)]
    vertices = np.column_stack([xx.ravel(), yy.ravel(), zz.ravel()])
    ny, nx = len(iy), len(ix)
    corner = (np.arange(ny - 1)[:, None] * nx + np.arange(nx - 1)[None, :]).ravel()
    tri = np.concatenate(
        [np.column_stack([corner, corner + 1, corner + nx + 1]), np.column_stack([corner, corner + nx + 1, corner + nx])]
    )
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(vertices), o3d.utility.Vector3iVector(tri.astype(np.int32)))
    mesh.vertex_colors = o3d.utility.Vector3dVector(height_colours(grid)[np.ix_(iy, ix)].reshape(-1, 3))
    return mesh


def mesh_stride(shape: tuple[int, int], stride: int, max_vertices: int) -> int:
    """The smallest stride >= `stride` whose mesh has at most `max_vertices` vertices."""
    ny, nx = shape
    while -(-ny // stride) * -(-nx // stride) > max_vertices:
        stride += 1
    return stride


def write_mesh_ply(path: Path, grid: HeightGrid, stride: int = 1) -> Path:
    """Binary PLY of `grid_mesh`, written atomically (open3d needs a .ply name, so via a temp dir)."""
    mesh = grid_mesh(grid, stride)
    with tempfile.TemporaryDirectory(prefix=".terrain_ply_", dir=Path(path).parent) as tmp:
        tmp_path = Path(tmp) / Path(path).name  # open3d picks the format by the .ply suffix
        if not o3d.io.write_triangle_mesh(str(tmp_path), mesh, write_ascii=False, write_vertex_normals=False):
            raise RuntimeError(f"{path}: open3d could not write the mesh")
        data = tmp_path.read_bytes()
    return write_bytes(path, data)
