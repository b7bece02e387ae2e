"""The terrain stage on synthetic Waymo-format logs against their ground truth terrain."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_json
from pacerplus.core.config import load_config
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.terrain.accuracy import evaluate

synth_presets = pytest.importorskip("pacerplus.synth.presets")
synth_generate = pytest.importorskip("pacerplus.synth.generate")


def _terrain_vs_truth(tmp: Path, preset: str, scenario: str) -> tuple[HeightGrid, HeightGrid, dict]:
    """Generate one scenario (small images: only the LiDAR matters here), ingest it, build its terrain."""
    log, run = tmp / "log", tmp / "run"
    (sc,) = [s for s in synth_presets.preset_scenarios(preset, 0, width=64, height=48) if s.name == scenario]
    seg = synth_presets.segment_name(preset, sc, 0)
    synth_generate.generate_segment(sc, seg, log, 0)
    config = load_config()
    for stage in ("ingest", "terrain"):
        run_stage(StageContext(stage, config, log, run, seg))
    out = run / seg / "terrain"
    meta = read_json(out / "terrain.json")
    grid = HeightGrid.load(out / "heightgrid.npz")
    shift = np.asarray(meta["origin_shift"], float)  # the truth is in the unshifted world frame
    grid = HeightGrid((grid.origin[0] + shift[0], grid.origin[1] + shift[1]), grid.cell, grid.heights + shift[2], grid.observed)
    return grid, HeightGrid.load(log / "ground_truth" / seg / "terrain.npz"), meta


def _check(grid: HeightGrid, truth: HeightGrid, meta: dict, curb: bool, bounds: tuple[float, float, float] = (0.03, 0.03, 0.03)) -> None:
    """Mean, 95th-percentile and curb errors under `bounds` (m)."""
    assert meta["source"] == "lidar"
    acc = evaluate(grid, truth)
    assert acc.observed_cells > 1000
    assert acc.mean_abs_error < bounds[0] and acc.p95_abs_error < bounds[1]
    if curb:
        assert acc.curb_edges > 50 and acc.curb_error < bounds[2]


def test_tiny_curb_log(tmp_path: Path) -> None:
    # measured: mean 0.048 mm, p95 5e-8 m (float noise: 1 um allowed), curb 0.66 mm
    _check(*_terrain_vs_truth(tmp_path, "tiny", "tiny"), curb=True, bounds=(0.00015, 1e-6, 0.002))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["walk_flat", "slope_walk", "crossing_group"])
def test_benchmark_logs(tmp_path: Path, scenario: str) -> None:
    _check(*_terrain_vs_truth(tmp_path, "benchmark", scenario), curb=scenario == "crossing_group")
