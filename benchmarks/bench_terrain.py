"""Terrain accuracy and speed against known ground (prints figures; asserts nothing).

    python benchmarks/bench_terrain.py                 # the analytic scenes (flat, curb, slope)
    python benchmarks/bench_terrain.py --synth DIR     # + every segment of a `pacerplus synth` log

Per case: mean and 95th percentile absolute height error on observed cells (cells on a true
step edge excluded), the curb height error (mean |estimated - true step|, probing 15 cm either
side of each true step edge: over edges whose two probes are observed, and over all edges on the
grid, filled cells included, and over the edges within 0.5 m of a pedestrian's path: the curbs
they step on, observed or not), the observed fraction, and wall time (whole stage for synthetic logs:
LiDAR decoding, accumulation, ground extraction, rasterising, writing the artefacts).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from pacerplus.core.artefacts import read_json  # noqa: E402
from pacerplus.core.config import load_config  # noqa: E402
from pacerplus.core.heightgrid import HeightGrid  # noqa: E402
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage  # noqa: E402
from pacerplus.stages.terrain import scenes  # noqa: E402
from pacerplus.stages.terrain.accumulate import inside_boxes  # noqa: E402
from pacerplus.stages.terrain.accuracy import Accuracy, evaluate  # noqa: E402
from pacerplus.stages.terrain.build import terrain_from_points  # noqa: E402
from pacerplus.stages.terrain.settings import TerrainSettings  # noqa: E402


def _row(name: str, acc: Accuracy, observed: float, seconds: float) -> str:
    curb = "-" if acc.curb_error is None else f"{acc.curb_error * 100:6.2f} ({acc.curb_true_height * 100:.0f} cm, {acc.curb_edges} edges)"
    curb_all = "-" if acc.curb_error_all is None else f"{acc.curb_error_all * 100:6.2f} ({acc.curb_edges_all})"
    curb_path = "-" if acc.curb_error_paths is None else f"{acc.curb_error_paths * 100:6.2f} ({acc.curb_edges_paths})"
    return (f"{name:44s} {acc.mean_abs_error * 100:7.2f} {acc.p95_abs_error * 100:7.2f}  {curb:27s} {curb_all:15s} {curb_path:15s}"
            f" {observed * 100:6.1f} {acc.observed_cells:8d} {seconds:8.2f}")


HEADER = (f"{'case':44s} {'mean cm':>7s} {'p95 cm':>7s}  {'curb err cm (observed)':27s} {'curb err (all)':15s} {'curb err (paths)':15s}"
          f" {'obs %':>6s} {'cells':>8s} {'time s':>8s}")


def bench_scenes(seeds: int) -> None:
    s = TerrainSettings()
    for kind in scenes.KINDS:
        for seed in range(seeds):
            scene = scenes.make_scene(kind, seed=seed)
            t = time.perf_counter()
            pts = scene.points[~inside_boxes(scene.points, scene.boxes, s.box_margin)]
            res = terrain_from_points(pts, {f"p{i}": tr for i, tr in enumerate(scene.trajectories)}, s)
            dt = time.perf_counter() - t
            print(_row(f"scene {kind} seed {seed} ({len(scene.points)} pts)", evaluate(res.grid, scene.truth, paths=scene.trajectories),
                       float(res.grid.observed.mean()), dt))


def _segments(log: Path) -> list[str]:
    return sorted(p.name for p in (log / "ground_truth").iterdir() if (p / "terrain.npz").exists())


def _in_truth_frame(grid: HeightGrid, shift: np.ndarray, truth: HeightGrid) -> HeightGrid:
    """`grid` (origin-shifted world) in the frame of the truth grid (see its meta)."""
    if truth.meta.get("origin_shifted", False):
        return grid
    return HeightGrid((grid.origin[0] + shift[0], grid.origin[1] + shift[1]), grid.cell, grid.heights + shift[2], grid.observed)


def _truth_paths(log: Path, seg: str) -> list[np.ndarray]:
    """The pedestrians' true pelvis paths (xy), from the ground-truth motion clips."""
    paths = []
    for clip in sorted((log / "ground_truth" / seg / "pedestrians").glob("*.npz")):
        with np.load(clip) as z:
            paths.append(np.asarray(z["root_pos"])[:, :2])
    return paths


def bench_synth(log: Path) -> None:
    config = load_config()
    with tempfile.TemporaryDirectory(prefix="bench_terrain_") as tmp:
        run = Path(tmp)
        for seg in _segments(log):
            ctx = lambda name: StageContext(name=name, config=config, log_dir=log, run_dir=run, segment=seg)  # noqa: E731
            run_stage(ctx("ingest"))
            t = time.perf_counter()
            run_stage(ctx("terrain"))
            dt = time.perf_counter() - t
            out = run / seg / "terrain"
            grid = HeightGrid.load(out / "heightgrid.npz")
            meta = read_json(out / "terrain.json")
            truth = HeightGrid.load(log / "ground_truth" / seg / "terrain.npz")
            shift = np.asarray(meta["origin_shift"], float)
            est = _in_truth_frame(grid, shift, truth)
            paths = _truth_paths(log, seg)
            print(_row(f"synth {seg[:38]}", evaluate(est, truth, paths=paths), meta["observed_fraction"], dt))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--synth", type=Path, default=None, help="a `pacerplus synth` output folder")
    p.add_argument("--seeds", type=int, default=2, help="seeds per analytic scene kind")
    args = p.parse_args(argv)
    print(HEADER)
    bench_scenes(args.seeds)
    if args.synth is not None:
        bench_synth(args.synth)
    return 0


if __name__ == "__main__":
    sys.exit(main())
