"""Street terrain: convex prisms (road, curbs, sidewalks, ramps, bumps) over a z = 0 road plane.

The same pieces give the MuJoCo geometry (boxes and convex meshes) and the analytic height
function, so the ground-truth HeightGrid is exact at every cell centre.
"""

from __future__ import annotations

import mujoco
import numpy as np

from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.synth.spec import TerrainPiece

BASE_Z = -0.5  # prisms stand on this level, below the road plane
TERRAIN_GROUP = 0  # MuJoCo geom group of the terrain
DECAL_GROUP = 3  # paint (lane markings): rendered only, not part of the height or the LiDAR scene
DECAL_MATERIAL = "marking"


def is_decal(piece: TerrainPiece) -> bool:
    return piece.material == DECAL_MATERIAL


def _profile_arrays(piece: TerrainPiece) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = piece.x if piece.axis == "x" else piece.y
    if piece.axis not in ("x", "y"):
        raise InputError(f"terrain piece '{piece.name}': axis must be 'x' or 'y', got {piece.axis!r}")
    coords = np.array([c for c, _ in piece.profile], dtype=float)
    heights = np.array([h for _, h in piece.profile], dtype=float)
    if len(coords) > 1 and np.any(np.diff(coords) <= 0):
        raise InputError(f"terrain piece '{piece.name}': profile coordinates must increase")
    inner = (coords > lo) & (coords < hi)
    knots = np.concatenate([[lo], coords[inner], [hi]])
    return knots, np.interp(knots, coords, heights)


def piece_height(piece: TerrainPiece, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Top height of `piece` at world (x, y); -inf outside its footprint."""
    knots, tops = _profile_arrays(piece)
    along = x if piece.axis == "x" else y
    h = np.interp(along, knots, tops)
    inside = (x >= piece.x[0]) & (x <= piece.x[1]) & (y >= piece.y[0]) & (y <= piece.y[1])
    return np.where(inside, h, -np.inf)


def terrain_height(pieces: tuple[TerrainPiece, ...], x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Ground height at world (x, y): the highest piece top, or the road plane z = 0 (decals ignored)."""
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    h = np.zeros(x.shape)
    for piece in pieces:
        if is_decal(piece):
            continue
        h = np.maximum(h, piece_height(piece, x, y))
    return h


def height_grid(pieces: tuple[TerrainPiece, ...], extent: tuple[float, float, float, float],
                cell: float) -> HeightGrid:
    """The terrain sampled at cell centres over extent (x0, x1, y0, y1)."""
    x0, x1, y0, y1 = extent
    nx, ny = int(round((x1 - x0) / cell)), int(round((y1 - y0) / cell))
    xs = x0 + (np.arange(nx) + 0.5) * cell
    ys = y0 + (np.arange(ny) + 0.5) * cell
    gx, gy = np.meshgrid(xs, ys)
    return HeightGrid(origin=(x0, y0), cell=cell, heights=terrain_height(pieces, gx, gy),
                      meta={"source": "synth analytic terrain"})


def prism_vertices(piece: TerrainPiece) -> np.ndarray:
    """Corner vertices [N, 3] of the prism (world coordinates)."""
    knots, tops = _profile_arrays(piece)
    verts = []
    for c, h in zip(knots, tops):
        for other in (piece.y if piece.axis == "x" else piece.x):
            for z in (BASE_Z, h):
                verts.append((c, other, z) if piece.axis == "x" else (other, c, z))
    return np.array(verts, dtype=float)


def add_terrain(spec: mujoco.MjSpec, pieces: tuple[TerrainPiece, ...], materials: dict[str, str],
                plane_size: float = 200.0) -> list[str]:
    """Add the road plane and every piece to the spec's world body; returns the geom names."""
    world = spec.worldbody
    plane = world.add_geom(name="terrain/road", type=mujoco.mjtGeom.mjGEOM_PLANE,
                           size=[plane_size, plane_size, 0.1], material=materials["asphalt"],
                           group=TERRAIN_GROUP)
    names = [plane.name]
    for piece in pieces:
        knots, tops = _profile_arrays(piece)
        gname = f"terrain/{piece.name}"
        group = DECAL_GROUP if is_decal(piece) else TERRAIN_GROUP
        if np.allclose(tops, tops[0]):
            half = [(piece.x[1] - piece.x[0]) / 2, (piece.y[1] - piece.y[0]) / 2, (tops[0] - BASE_Z) / 2]
            centre = [sum(piece.x) / 2, sum(piece.y) / 2, (tops[0] + BASE_Z) / 2]
            world.add_geom(name=gname, type=mujoco.mjtGeom.mjGEOM_BOX, size=half, pos=centre,
                           material=materials[piece.material], group=group)
        else:
            mesh = spec.add_mesh(name=f"mesh_{piece.name}")
            mesh.uservert = prism_vertices(piece).ravel().tolist()
            world.add_geom(name=gname, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh.name,
                           material=materials[piece.material], group=group)
        names.append(gname)
    return names
