"""I/O and pipeline benchmark: prints figures, asserts nothing.

1. Waymo v2 I/O at Waymo-like sizes (5 cameras, 64 x 2650 TOP range image): writer and
   streamed reader throughput, range image -> points time, and the reader's peak memory
   (the streamed read must not grow with the segment's length).
2. Pipeline: wall time and peak memory per stage from the Snakemake benchmark files of a run
   (RUN/benchmarks/), per pedestrian-second of track, and the share of time in physics.

    python benchmarks/bench_io.py                       # I/O part + pipeline on a fresh tiny synthetic log
    python benchmarks/bench_io.py --run runs/demo       # pipeline part from an existing run
    python benchmarks/bench_io.py --io-only
"""

from __future__ import annotations

import argparse
import csv
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from pacerplus.core.artefacts import read_json
from pacerplus.pipeline.registry import STAGES
from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo import writer as w
from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds


def _rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def bench_io(frames: int, root: Path) -> None:
    rng = np.random.default_rng(0)
    width, height = 960, 640
    img = (rng.random((height, width, 3)) * 255).astype(np.uint8)
    jpeg = cv2.imencode(".jpg", cv2.GaussianBlur(img, (0, 0), 3))[1].tobytes()
    h, wd = 64, 2650
    incl = np.linspace(np.deg2rad(-17.6), np.deg2rad(2.4), h)
    ext = np.eye(4)
    ext[:3, 3] = [1.4, 0.0, 2.2]
    rimg = np.zeros((h, wd, 4), np.float32)
    rimg[..., 0] = rng.uniform(2, 70, (h, wd))
    rimg[rng.random((h, wd)) < 0.2, 0] = 0
    intr = [1000.0, 1000.0, width / 2, height / 2, 0, 0, 0, 0, 0]
    t0 = time.perf_counter()
    with w.SegmentWriter(root, "bench") as out:
        for cam in range(1, 6):
            out.add("camera_calibration", w.camera_calibration_row(cam, intr, np.eye(4), width, height))
        out.add("lidar_calibration", w.lidar_calibration_row(1, ext, incl[0], incl[-1], incl))
        for f in ("camera_box", "lidar_box", "camera_hkp", "lidar_hkp"):
            out.declare(f)
        for k in range(frames):
            ts = 1_000_000 + k * 100_000
            out.add("vehicle_pose", w.vehicle_pose_row(ts, np.eye(4)))
            for cam in range(1, 6):
                out.add("camera_image", w.camera_image_row(ts, cam, jpeg, np.eye(4)))
            out.add("lidar", w.lidar_row(ts, 1, rimg))
    t_write = time.perf_counter() - t0
    size_mb = sum(p.stat().st_size for p in root.rglob("*.parquet")) / 1e6
    reader = SegmentReader(root, "bench")
    rss0 = _rss_mb()
    t0 = time.perf_counter()
    n_bytes = 0
    for _, rows in reader.iter_frames("camera_image", ["key.camera_name", "[CameraImageComponent].image"]):
        n_bytes += sum(len(b) for b in rows.column("[CameraImageComponent].image").to_pylist())
    t_images = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_points = sum(len(c[1]) for _, c in iter_point_clouds(reader))
    t_points = time.perf_counter() - t0
    rss1 = _rss_mb()
    t0 = time.perf_counter()
    for _ in range(5):
        ri.points_from_range_image(rimg, ext, incl)
    t_conv = (time.perf_counter() - t0) / 5
    print(f"Waymo v2 I/O, {frames} frames x (5 cameras {width}x{height} JPEG {len(jpeg) / 1e3:.0f} kB + range image {h}x{wd}x4)")
    print(f"  write            {t_write:6.2f} s   {frames / t_write:6.1f} frames/s   {size_mb:.0f} MB on disk")
    print(f"  stream images    {t_images:6.2f} s   {frames / t_images:6.1f} frames/s   {n_bytes / 1e6 / t_images:.0f} MB/s")
    print(f"  stream points    {t_points:6.2f} s   {frames / t_points:6.1f} frames/s   {n_points / frames:.0f} points/frame")
    print(f"  range image -> points  {t_conv * 1e3:.1f} ms per {h}x{wd} image")
    print(f"  peak RSS growth while streaming {rss1 - rss0:.0f} MB (log is {size_mb:.0f} MB; process peak {rss1:.0f} MB)")


def read_benchmarks(run_dir: Path) -> dict[str, list[dict[str, float]]]:
    """Stage -> rows of Snakemake's benchmark files (s, max_rss in MB, cpu_time)."""
    out: dict[str, list[dict[str, float]]] = {}
    for path in sorted((run_dir / "benchmarks").rglob("*.tsv")):
        rel = path.relative_to(run_dir / "benchmarks").parts  # segment/stage.tsv or segment/stage/ped.tsv
        stage = rel[1].removesuffix(".tsv")
        stage = "ingest (per pedestrian)" if stage == "ingest" and len(rel) == 3 else stage
        with open(path) as f:
            for row in csv.DictReader(f, delimiter="\t"):
                out.setdefault(stage, []).append({k: _num(row.get(k)) for k in ("s", "max_rss", "cpu_time")})
    return out


def _num(v: str | None) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):
        return float("nan")


def pedestrian_seconds(run_dir: Path) -> float:
    total = 0.0
    for seg in run_dir.glob("*/ingest/segment.json"):
        info = read_json(seg)
        for pid in info["pedestrians"]:
            p = info["pedestrian_info"][pid]
            total += p["last_t"] - p["first_t"] + 1.0 / info["frame_rate_hz"]
    return total


def bench_pipeline(run_dir: Path, wall: float | None) -> None:
    rows = read_benchmarks(run_dir)
    if not rows:
        print(f"no benchmark files under {run_dir / 'benchmarks'}")
        return
    ped_s = pedestrian_seconds(run_dir)
    order = [s for s in ("ingest", "ingest (per pedestrian)", *STAGES[1:]) if s in rows]
    total = sum(r["s"] for v in rows.values() for r in v)
    print(f"\nPipeline stages of {run_dir} ({ped_s:.1f} pedestrian-seconds of tracks)")
    print(f"  {'stage':<24}{'jobs':>5}{'wall s':>9}{'s/ped-s':>9}{'share':>8}{'peak MB':>9}")
    for stage in order:
        v = rows[stage]
        s = sum(r["s"] for r in v)
        peak = max(r["max_rss"] for r in v)
        print(f"  {stage:<24}{len(v):>5}{s:>9.1f}{s / ped_s if ped_s else float('nan'):>9.2f}"
              f"{100 * s / total:>7.1f}%{peak:>9.0f}")
    sim = sum(r["s"] for r in rows.get("simulate", []))
    print(f"  sum of job wall times {total:.1f} s; physics (simulate) share {100 * sim / total:.1f}%")
    peak = max(r["max_rss"] for v in rows.values() for r in v)
    print(f"  peak job memory {peak:.0f} MB (max_rss of the largest job)")
    if wall is not None:
        print(f"  end-to-end wall time of `pacerplus run` {wall:.1f} s")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", type=Path, default=None, help="existing run folder to report on")
    ap.add_argument("--frames", type=int, default=20, help="frames in the I/O benchmark segment")
    ap.add_argument("--io-only", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.run is None:
            bench_io(args.frames, Path(tmp) / "io")
        if args.io_only:
            return
        run_dir, wall = args.run, None
        if run_dir is None:
            log, run_dir = Path(tmp) / "log", Path(tmp) / "run"
            env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "osmesa"))
            subprocess.run([sys.executable, "-m", "pacerplus", "synth", "--preset", "tiny", "--seed", "0",
                            "--out", str(log)], check=True, env=env, capture_output=True)
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(run_dir), "--cores", "2"],
                           env=env, capture_output=True)
            wall = time.perf_counter() - t0
        bench_pipeline(run_dir, wall)


if __name__ == "__main__":
    main()
