"""Small analytic street scenes with known ground, for the terrain tests and the benchmark.

A scene is ground (flat, a 15 cm curb, or a ramp) sampled as noisy LiDAR-like returns, plus
clutter the ground filter must reject: a labelled car, an unlabelled parked car, a pole, a wall,
a labelled pedestrian and a few multipath returns below the ground. Nothing here is ray traced:
the ground under a car is simply not sampled (as a real sensor would not see it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.terrain.accumulate import Boxes

KINDS = ("flat", "curb", "slope")
CURB_Y = 2.0  # the curb edge runs along x at this y (kerb top for y > CURB_Y)
CURB_HEIGHT = 0.15
SLOPE = 0.08  # rise per metre along x for the 'slope' scene
EXTENT = (-6.0, 6.0, -4.0, 5.0)  # x_min, x_max, y_min, y_max of the sampled area


def ground_height(kind: str, xy: np.ndarray) -> np.ndarray:
    """True ground height (m) at world xy [...,2] for a scene kind."""
    xy = np.asarray(xy, dtype=float)
    if kind == "flat":
        return np.zeros(xy.shape[:-1])
    if kind == "curb":
        return np.where(xy[..., 1] > CURB_Y, CURB_HEIGHT, 0.0)
    if kind == "slope":
        return SLOPE * xy[..., 0]
    raise ValueError(f"unknown scene kind {kind!r} (kinds: {', '.join(KINDS)})")


@dataclass(frozen=True)
class Scene:
    kind: str
    points: np.ndarray  # [N,3] accumulated world returns (all clutter included)
    boxes: Boxes  # labelled boxes (car + pedestrian)
    trajectories: list[np.ndarray]  # pedestrian paths [T,2]
    truth: HeightGrid  # 2 cm ground truth


def _box_surface(rng: np.random.Generator, centre, size, heading, n: int, ground_z: float) -> np.ndarray:
    """Returns on the top and the four sides of a box standing on the ground."""
    l, w, h = size
    u = rng.uniform(-0.5, 0.5, size=(n, 3))
    face = rng.integers(0, 5, size=n)
    u[face == 0, 2] = 0.5
    u[face == 1, 0] = 0.5
    u[face == 2, 0] = -0.5
    u[face == 3, 1] = 0.5
    u[face == 4, 1] = -0.5
    local = u * np.array([l, w, h])
    c, s = np.cos(heading), np.sin(heading)
    world = np.stack([c * local[:, 0] - s * local[:, 1], s * local[:, 0] + c * local[:, 1], local[:, 2]], axis=1)
    world += np.array([centre[0], centre[1], ground_z + h / 2])
    keep = world[:, 2] > ground_z + 0.25  # the sensor sees no underbody
    return world[keep]


def make_scene(kind: str, seed: int = 0, density: float = 900.0, noise: float = 0.01) -> Scene:
    """A scene of `kind` with ~`density` ground returns per m^2 and Gaussian range noise (m)."""
    rng = np.random.default_rng(seed)
    x0, x1, y0, y1 = EXTENT
    n_ground = int(density * (x1 - x0) * (y1 - y0))
    xy = rng.uniform([x0, y0], [x1, y1], size=(n_ground, 2))
    car = ((-2.5, -1.5), (4.5, 1.9, 1.5), 0.1)  # labelled, on the road
    parked = ((3.5, -2.6), (4.2, 1.8, 1.45), 0.0)  # not labelled
    under = np.zeros(len(xy), dtype=bool)
    for (cx, cy), (l, w, _), hd in (car, parked):
        c, s = np.cos(-hd), np.sin(-hd)
        dx, dy = xy[:, 0] - cx, xy[:, 1] - cy
        under |= (np.abs(c * dx - s * dy) < l / 2) & (np.abs(s * dx + c * dy) < w / 2)
    xy = xy[~under]
    ground = np.column_stack([xy, ground_height(kind, xy) + rng.normal(0, noise, len(xy))])

    parts = [ground]
    for (cx, cy), size, hd in (car, parked):
        gz = float(ground_height(kind, np.array([cx, cy])))
        parts.append(_box_surface(rng, (cx, cy), size, hd, 6000, gz))
    # A pole (r = 6 cm, 3 m) on the kerb side, and a wall along the far edge.
    a = rng.uniform(0, 2 * np.pi, 3000)
    pole_xy = np.array([1.0, 3.2]) + 0.06 * np.column_stack([np.cos(a), np.sin(a)])
    pole_z = ground_height(kind, pole_xy) + rng.uniform(0.0, 3.0, len(a))
    parts.append(np.column_stack([pole_xy, pole_z]))
    wx = rng.uniform(x0, x1, 8000)
    wall_xy = np.column_stack([wx, np.full_like(wx, y1 - 0.3)])
    parts.append(np.column_stack([wall_xy, ground_height(kind, wall_xy) + rng.uniform(0.0, 3.0, len(wx))]))
    # A labelled pedestrian standing at (0, 0.5), and multipath returns under the ground.
    ped_c = np.array([0.0, 0.5])
    ped_xy = ped_c + rng.normal(0, 0.12, size=(1500, 2))
    parts.append(np.column_stack([ped_xy, ground_height(kind, ped_xy) + rng.uniform(0.05, 1.75, 1500)]))
    ghost_xy = rng.uniform([x0, y0], [x1, y1], size=(40, 2))
    parts.append(np.column_stack([ghost_xy, ground_height(kind, ghost_xy) - rng.uniform(0.3, 1.5, 40)]))
    points = np.concatenate(parts)

    gz_car = float(ground_height(kind, np.array(car[0])))
    gz_ped = float(ground_height(kind, ped_c))
    boxes = Boxes(
        centre=np.array([[car[0][0], car[0][1], gz_car + car[1][2] / 2], [ped_c[0], ped_c[1], gz_ped + 0.9]]),
        size=np.array([car[1], (0.6, 0.6, 1.8)]),
        heading=np.array([car[2], 0.0]),
    )
    t = np.linspace(0, 1, 40)[:, None]
    trajectories = [
        np.array([-4.0, 0.5]) + t * np.array([8.0, 0.0]),  # along the road
        np.array([0.5, -1.0]) + t * np.array([0.0, 5.0]),  # stepping up the curb
    ]
    truth = truth_grid(kind, cell=0.02)
    return Scene(kind, points, boxes, trajectories, truth)


def truth_grid(kind: str, cell: float) -> HeightGrid:
    """The scene's exact ground as a HeightGrid over its sampled area."""
    x0, x1, y0, y1 = EXTENT
    nx, ny = int(round((x1 - x0) / cell)), int(round((y1 - y0) / cell))
    grid = HeightGrid(origin=(x0, y0), cell=cell, heights=np.zeros((ny, nx)))
    xs, ys = grid.cell_centres()
    xx, yy = np.meshgrid(xs, ys)
    return HeightGrid(origin=(x0, y0), cell=cell, heights=ground_height(kind, np.stack([xx, yy], axis=-1)))
