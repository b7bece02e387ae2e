"""Synthetic log generation speed: frames/s per component (wall and CPU), per preset scenario.

Run: OMP_NUM_THREADS=1 MUJOCO_GL=osmesa python benchmarks/bench_synth.py [--preset tiny|demo|benchmark]
     [--only NAME,...] [--width W --height H]
Prints figures; never asserts. Wall time includes waiting for a shared CPU (see the load average
printed with the figures); CPU time is this process's own.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])

from pacerplus.synth.generate import generate_preset  # noqa: E402
from pacerplus.synth.presets import preset_scenarios  # noqa: E402

COMPONENTS = ("setup", "pose", "render", "jpeg", "labels", "lidar", "ground_truth")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--preset", default="tiny")
    ap.add_argument("--only", default=None)
    ap.add_argument("--width", type=int, default=None)
    ap.add_argument("--height", type=int, default=None)
    args = ap.parse_args()
    scenarios = {s.name: s for s in preset_scenarios(args.preset, 0, args.width, args.height)}
    only = args.only.split(",") if args.only else None
    print(f"load average before: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        results = generate_preset(args.preset, 0, out, width=args.width, height=args.height, only=only)
        total = time.perf_counter() - t
        size = sum(f.stat().st_size for f in __import__("pathlib").Path(out).rglob("*") if f.is_file())
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    head = f"{'segment':44s} {'frames':>6s} {'cams':>4s} {'size':>9s} " + " ".join(f"{c:>12s}" for c in COMPONENTS)
    print(head)
    print(f"{'':44s} {'':6s} {'':4s} {'':9s} " + " ".join(f"{'fps wall/cpu':>12s}" for _ in COMPONENTS))
    for segment, tm in results:
        sc = scenarios[segment.split("_", 2)[2].rsplit("_seed", 1)[0]]
        cells = []
        for c in COMPONENTS:
            wall, cpu = tm.seconds.get(c, 0.0), tm.cpu_seconds.get(c, 0.0)
            cells.append(f"{tm.frames / wall if wall else 0:5.1f}/{tm.frames / cpu if cpu else 0:5.1f}".rjust(12))
        print(f"{segment:44s} {tm.frames:6d} {len(sc.cameras):4d} {sc.width}x{sc.height:<4d} " + " ".join(cells))
    frames = sum(tm.frames for _, tm in results)
    wall = sum(sum(tm.seconds.values()) for _, tm in results)
    cpu = sum(sum(tm.cpu_seconds.values()) for _, tm in results)
    print(f"total: {frames} log frames in {total:.1f} s wall ({frames / total:.2f} frames/s), "
          f"{cpu:.1f} s CPU ({frames / cpu:.2f} frames/s per core); components sum {wall:.1f} s; output {size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
