"""Terrain core on analytic scenes: flat ground, a 15 cm curb and a ramp, with cars, a pole and a wall."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from pacerplus.core.errors import InputError
from pacerplus.stages.terrain import scenes
from pacerplus.stages.terrain.accumulate import Boxes, in_corridor, inside_boxes, trajectory_samples
from pacerplus.stages.terrain.accuracy import evaluate, step_edges, step_heights
from pacerplus.stages.terrain.build import TerrainResult, terrain_from_points
from pacerplus.stages.terrain.ground import extract_ground
from pacerplus.stages.terrain.settings import TerrainSettings

SETTINGS = TerrainSettings()


@functools.lru_cache(maxsize=8)
def _build(kind: str, seed: int = 0, settings: TerrainSettings = SETTINGS) -> tuple[scenes.Scene, TerrainResult]:
    scene = scenes.make_scene(kind, seed=seed)
    pts = scene.points[~inside_boxes(scene.points, scene.boxes, settings.box_margin)]
    trajectories = {f"ped{i}": t for i, t in enumerate(scene.trajectories)}
    return scene, terrain_from_points(pts, trajectories, settings)


@pytest.fixture(params=scenes.KINDS)
def built(request: pytest.FixtureRequest) -> tuple[scenes.Scene, TerrainResult]:
    return _build(request.param)


def test_height_error_on_observed_cells_is_a_few_mm(built) -> None:
    scene, result = built
    acc = evaluate(result.grid, scene.truth)
    assert acc.observed_cells > 10_000
    assert acc.mean_abs_error < 0.003  # measured 1.07 (flat), 1.08 (curb), 1.18 mm (slope)
    assert acc.p95_abs_error < 0.007  # measured 2.6, 2.7, 3.0 mm


def test_every_cell_is_near_truth_including_filled_ones(built) -> None:
    scene, result = built
    grid = result.grid
    xs, ys = grid.cell_centres()
    xy = np.stack(np.meshgrid(xs, ys), axis=-1)
    x0, x1, y0, y1 = scenes.EXTENT
    inside = (xy[..., 0] > x0 + 0.1) & (xy[..., 0] < x1 - 0.1) & (xy[..., 1] > y0 + 0.1) & (xy[..., 1] < y1 - 0.1)
    # In the corridor and away from the curb edge, even the holes (under the cars, under the
    # pedestrian) are filled sensibly.
    samples = trajectory_samples(scene.trajectories, 0.1)
    corridor = in_corridor(xy.reshape(-1, 2), samples, SETTINGS.corridor_radius).reshape(inside.shape)
    away = np.abs(xy[..., 1] - scenes.CURB_Y) > 0.3 if scene.kind == "curb" else np.ones(inside.shape, bool)
    err = np.abs(grid.heights - scenes.ground_height(scene.kind, xy))[inside & away & corridor]
    assert np.percentile(err, 99) < 0.05
    assert err.max() < 0.15  # no car roof (1.5 m), pole or wall survived


def test_curb_is_recovered_as_a_step_not_a_ramp() -> None:
    scene, result = _build("curb")
    acc = evaluate(result.grid, scene.truth)
    assert acc.curb_true_height == pytest.approx(scenes.CURB_HEIGHT)
    assert acc.curb_edges > 100
    assert acc.curb_error < 0.004  # measured 1.6 mm
    # Sharpness: one cell (5 cm) either side of the edge already shows the full 15 cm.
    edges = step_edges(scene.truth)
    edges = edges[np.abs(edges[:, 0]) < 4.0]
    near = step_heights(result.grid, edges, offset=1.5 * result.grid.cell)
    assert np.median(near) == pytest.approx(scenes.CURB_HEIGHT, abs=0.03)
    assert np.mean(np.abs(near - scenes.CURB_HEIGHT) < 0.03) > 0.8


def test_slope_is_kept_not_flattened() -> None:
    scene, result = _build("slope")
    grid = result.grid
    sel = grid.observed.copy()
    xs, ys = grid.cell_centres()
    xx, _ = np.meshgrid(xs, ys)
    slope = np.polyfit(xx[sel], grid.heights[sel], 1)[0]
    assert slope == pytest.approx(scenes.SLOPE, abs=0.005)


def test_clutter_is_not_ground() -> None:
    scene = scenes.make_scene("curb", seed=1)
    ground, stats = extract_ground(scene.points, SETTINGS)
    assert stats.ground < stats.after_outliers < stats.input_points
    truth = scenes.ground_height("curb", ground[:, :2])
    # The unlabelled parked car, the pole and the wall are rejected without any box.
    assert np.mean(np.abs(ground[:, 2] - truth) < 0.05) > 0.995
    assert np.abs(ground[:, 2] - truth).max() < 0.5


def test_labelled_boxes_drop_their_points_with_margin() -> None:
    boxes = Boxes(centre=np.array([[0.0, 0.0, 1.0]]), size=np.array([[4.0, 2.0, 2.0]]), heading=np.array([np.pi / 2]))
    pts = np.array([[0.0, 1.9, 1.0], [1.2, 0.0, 1.0], [1.4, 0.0, 1.0], [0.0, 0.0, 2.2], [0.0, 0.0, 2.4]])
    # Rotated by 90 degrees: the 4 m length runs along y; margin 0.3 m.
    assert inside_boxes(pts, boxes, margin=0.3).tolist() == [True, True, False, True, False]


def test_corridor_keeps_the_grid_small() -> None:
    scene, result = _build("flat")
    x0, x1, y0, y1 = result.grid.extent
    assert x1 - x0 < 8.0 + 2 * (SETTINGS.corridor_radius + SETTINGS.grid_margin) + 0.2
    wide = TerrainSettings(corridor_radius=1.0)
    _, narrow = _build("flat", settings=wide)
    assert narrow.grid.heights.size < result.grid.heights.size
    assert narrow.ground_stats.input_points < result.ground_stats.input_points


def test_pedestrian_without_ground_points_is_a_named_error() -> None:
    scene = scenes.make_scene("flat")
    far = {"ped_ok": scene.trajectories[0], "ped_far": np.array([[40.0, 40.0], [41.0, 40.0]])}
    with pytest.raises(InputError, match="ped_far"):
        terrain_from_points(scene.points, far, SETTINGS, source="log/lidar/seg.parquet")


def test_same_input_gives_identical_grid() -> None:
    _, a = _build.__wrapped__("curb", seed=3)
    _, b = _build.__wrapped__("curb", seed=3)
    assert np.array_equal(a.grid.heights, b.grid.heights)
    assert np.array_equal(a.grid.observed, b.grid.observed)


def test_foot_heights_reject_high_returns_where_lidar_is_too_sparse() -> None:
    rng = np.random.default_rng(5)
    # Sparse far-range rings of ground, and a 4 x 4 m awning 3.5 m up over the path that hides
    # the ground under it: wider than the envelope window, so only the foot heights can tell.
    ring_x = np.arange(-6.0, 6.01, 0.8)
    ground = np.array([[x, y, 0.0] for x in ring_x for y in np.arange(-3.0, 3.01, 0.3)])
    ground = ground[(np.abs(ground[:, 0]) > 2.0) | (np.abs(ground[:, 1]) > 2.0)]
    awning = np.column_stack([rng.uniform(-2, 2, 6000), rng.uniform(-2, 2, 6000), np.full(6000, 3.5)])
    pts = np.concatenate([ground, awning])
    path = np.column_stack([np.linspace(-4, 4, 20), np.zeros(20)])
    s = TerrainSettings(min_ground_points_per_pedestrian=1)
    plain = terrain_from_points(pts, {"p": path}, s)
    with_feet = terrain_from_points(pts, {"p": np.column_stack([path, np.zeros(20)])}, s)
    assert plain.grid.heights.max() > 3.0  # without the foot prior, the awning passes as ground
    assert with_feet.grid.heights.max() < 0.01
    assert with_feet.ground_points_per_pedestrian["p"] > 0


def test_foot_heights_keep_a_curb_hidden_from_the_lidar_near_the_path() -> None:
    scene = scenes.make_scene("curb", seed=6)
    pts = scene.points[~inside_boxes(scene.points, scene.boxes, SETTINGS.box_margin)]
    # A LiDAR shadow (say, behind a parked van) hides a 7 x 1.8 m strip of ground along the curb.
    shadow = (np.abs(pts[:, 0] - 0.5) < 3.5) & (np.abs(pts[:, 1] - scenes.CURB_Y) < 0.9)
    pts = pts[~shadow]
    rng = np.random.default_rng(6)
    crossing = trajectory_samples([scene.trajectories[1]], 0.13)  # 10 Hz at 1.3 m/s
    feet = scenes.ground_height("curb", crossing) + 0.04 + rng.normal(0, 0.01, len(crossing))  # biased, noisy labels
    trajectories = {"road": scene.trajectories[0], "crossing": np.column_stack([crossing, feet])}
    probes = np.array([[0.5, scenes.CURB_Y - 0.4], [0.5, scenes.CURB_Y + 0.4]])
    with_prior = terrain_from_points(pts, trajectories, SETTINGS)
    without = terrain_from_points(pts, trajectories, TerrainSettings(foot_prior=False))
    assert with_prior.foot_prior_cells >= 8  # the samples inside the shadow (1.8 m at 0.13 m spacing, minus clearance)
    assert with_prior.foot_offsets["crossing"] == pytest.approx(-0.04, abs=0.01)
    assert np.allclose(with_prior.grid.height_at(probes), [0.0, scenes.CURB_HEIGHT], atol=0.03)
    assert not np.allclose(without.grid.height_at(probes), [0.0, scenes.CURB_HEIGHT], atol=0.03)  # a ramp
    grid = with_prior.grid
    cells = np.floor((probes - np.array(grid.origin)) / grid.cell).astype(int)
    assert not grid.observed[cells[:, 1], cells[:, 0]].any()  # cells set from foot heights stay unobserved


def test_in_corridor_measures_distance_to_the_path() -> None:
    samples = trajectory_samples([np.array([[0.0, 0.0], [10.0, 0.0]])], spacing=0.05)
    pts = np.array([[5.0, 2.9], [5.0, 3.1], [-2.9, 0.0], [-3.1, 0.0], [12.0, 2.0], [12.0, 3.0], [50.0, 0.0]])
    assert in_corridor(pts, samples, 3.0).tolist() == [True, False, True, False, True, False, False]


def test_horizontal_test_on_planes_lone_scan_lines_and_isolated_returns() -> None:
    from pacerplus.stages.terrain.ground import horizontal_mask

    rng = np.random.default_rng(7)
    ground = np.column_stack([rng.uniform(0, 2, 400), rng.uniform(0, 2, 400), np.zeros(400)])
    wall = np.column_stack([np.full(400, 5.0), rng.uniform(0, 2, 400), rng.uniform(0, 2, 400)])
    t = np.arange(0, 1.5, 0.07)
    ground_line = np.column_stack([10 + t, np.zeros_like(t), np.zeros_like(t)])  # a sparse scan line on the road
    pole_line = np.column_stack([np.full_like(t, 20.0), np.zeros_like(t), t])  # a vertical column of returns
    lone = np.array([[30.0, 0.0, 0.0], [40.0, 0.0, 1.0]])
    pts = np.concatenate([ground, wall, ground_line, pole_line, lone])
    ok = horizontal_mask(pts, SETTINGS)
    n = [len(ground), len(wall), len(ground_line), len(pole_line), len(lone)]
    parts = np.split(ok, np.cumsum(n)[:-1])
    assert parts[0].mean() > 0.95 and parts[1].mean() < 0.05
    assert parts[2].mean() > 0.9 and parts[3].mean() < 0.1
    assert parts[4].all()  # no neighbours: left to the envelope and foot-height tests
