"""Rasterising ground returns: medians per cell, the observed flag, hole filling."""

from __future__ import annotations

import numpy as np
import pytest

from pacerplus.stages.terrain.raster import cell_medians, fill_holes, grid_frame, grow_median


def test_cell_median_and_counts() -> None:
    pts = np.array([[0.01, 0.01, 1.0], [0.02, 0.03, 3.0], [0.04, 0.02, 2.0], [0.07, 0.01, 5.0], [0.06, 0.02, 7.0]])
    med, counts = cell_medians(pts, origin=(0.0, 0.0), shape=(2, 2), cell=0.05)
    assert counts.tolist() == [[3, 2], [0, 0]]
    assert med[0, 0] == 2.0 and med[0, 1] == 6.0 and np.isnan(med[1]).all()


def test_grid_frame_snaps_to_cells() -> None:
    origin, shape = grid_frame(np.array([[0.12, -0.31], [2.0, 1.0]]), pad=0.5, cell=0.05)
    assert np.allclose(np.array(origin) / 0.05, np.round(np.array(origin) / 0.05))
    assert origin[0] <= 0.12 - 0.5 and origin[1] <= -0.81
    assert origin[0] + shape[1] * 0.05 >= 2.5 and origin[1] + shape[0] * 0.05 >= 1.5


def test_small_gap_at_a_step_takes_one_side() -> None:
    h = np.zeros((20, 20))
    h[10:] = 0.15
    known = np.ones_like(h, bool)
    known[9:11, 5] = False
    filled, k = grow_median(h, known, iterations=2)
    assert k.all()
    assert set(np.round(filled[9:11, 5], 6)) <= {0.0, 0.15}


def test_large_hole_on_a_ramp_is_filled_exactly_and_observed_cells_untouched() -> None:
    yy, xx = np.mgrid[0:80, 0:100]
    h = 0.004 * xx + 0.002 * yy
    observed = np.ones_like(h, bool)
    observed[20:60, 30:70] = False
    observed[:, 95:] = False  # an edge strip with no returns
    noisy = np.where(observed, h, 99.0)
    filled = fill_holes(noisy, observed, grow_iterations=3)
    assert np.array_equal(filled[observed], h[observed])
    assert np.abs(filled - h)[20:60, 30:70].max() < 1e-6
    assert np.abs(filled - h)[:, 95:].max() < 0.03


def test_fill_holes_keeps_a_curb_sharp_through_a_gap() -> None:
    h = np.zeros((30, 30))
    h[15:] = 0.15
    observed = np.ones_like(h, bool)
    observed[13:17, 10:13] = False  # a 4 x 3 cell gap straddling the edge
    filled = fill_holes(np.where(observed, h, -5.0), observed, grow_iterations=5)
    # Inside the gap the edge may move by a cell, but no cell takes an in-between (ramp) height.
    assert set(np.round(filled[13:17, 10:13].ravel(), 9)) <= {0.0, 0.15}
    assert (np.diff(filled, axis=0) >= 0).all()


def test_accuracy_counts_curb_edges_by_coverage_and_by_path() -> None:
    from pacerplus.core.heightgrid import HeightGrid
    from pacerplus.stages.terrain.accuracy import evaluate

    truth_h = np.zeros((100, 100))
    truth_h[50:] = 0.15
    truth = HeightGrid((0.0, 0.0), 0.02, truth_h)
    est_h = np.zeros((40, 40))
    est_h[20:] = 0.15
    est_h[:, 20:] = np.linspace(0, 0.15, 40)[:, None]  # the right half: a ramp instead of the step
    observed = np.ones((40, 40), bool)
    observed[:, 20:] = False  # the ramp half is filled, not observed
    est = HeightGrid((0.0, 0.0), 0.05, est_h, observed)
    crossing_the_step = [np.array([[0.5, 0.2], [0.5, 1.8]])]  # over the sharp, observed half
    acc = evaluate(est, truth, paths=crossing_the_step)
    assert acc.curb_error is not None and acc.curb_error < 0.01 and acc.curb_true_height == pytest.approx(0.15)
    assert acc.curb_error_all > acc.curb_error and acc.curb_edges_all > acc.curb_edges > 0
    assert acc.curb_error_paths is not None and acc.curb_error_paths < 0.01
    assert evaluate(est, truth, paths=[np.array([[1.5, 0.2], [1.5, 1.8]])]).curb_error_paths > 0.05
    assert evaluate(est, truth, paths=[np.array([[0.2, 0.5], [1.8, 0.5]])]).curb_edges_paths == 0  # never crosses


def test_denoise_reduces_noise_and_keeps_a_step() -> None:
    from pacerplus.stages.terrain.raster import denoise_observed

    rng = np.random.default_rng(1)
    truth = np.zeros((60, 60))
    truth[30:] = 0.15
    noisy = truth + rng.normal(0, 0.01, truth.shape)
    observed = rng.random(truth.shape) < 0.7
    out = denoise_observed(np.where(observed, noisy, 0.0), observed)
    before = np.abs(noisy - truth)[observed].mean()
    after = np.abs(out - truth)[observed].mean()
    assert after < 0.75 * before
    assert np.abs(out - truth)[observed].max() < 0.05  # no cell pulled to mid-step
    assert np.array_equal(out[~observed], np.zeros((~observed).sum()))  # unobserved cells untouched
