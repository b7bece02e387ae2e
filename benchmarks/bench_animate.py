"""`pacerplus animate` against issue 27's goals (prints figures; asserts nothing).

    nice -n 10 python benchmarks/bench_animate.py                       # the config's controller (speed), into runs/bench_animate
    nice -n 10 python benchmarks/bench_animate.py --controller guarded

1. examples/wave_at_car.yaml as shipped (8 s, the demo street, the right hand waving from 2 s to 5 s):
   the fraction of the content window [2, 5) s in which the simulated right wrist is above the right
   shoulder (also between the blend ramps only), the trajectory error and the falls (animate.json).
2. A 10 s single-pedestrian spec (flat ground, a 13 m walk at 1.3 m/s waving from 3 s to 6 s): the
   command's CPU and wall seconds (goal: <= 60 s once the policy controller exists).
Each run is one `pacerplus animate SPEC --out DIR` in a child process.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from pacerplus.animate.runner import SUMMARY
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import read_npz

ROOT = Path(__file__).resolve().parents[1]
WAVE = ROOT / "examples" / "wave_at_car.yaml"
TEN_S = """scene: {flat: true}
pedestrians:
  - id: walker
    path: [[0, 0], [13, 0]]
    speed: 1.3
    duration: 10
    content:
      - {motion: wave_right, parts: right_arm, start: 3, duration: 3, blend: 0.4}
"""
GOAL = {"above": 0.8, "trajectory_error_m": 0.15, "falls": 0, "seconds_10s": 60.0}


def animate(spec: Path, out: Path, controller: str | None) -> tuple[float, float]:
    """Run the CLI in a child process; (CPU s, wall s) of that child."""
    args = [str(Path(sys.executable).with_name("pacerplus")), "animate", str(spec), "--out", str(out), "--force"]
    if controller:
        args += ["--controller", controller]
    before, wall = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    subprocess.run(args, check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime), time.perf_counter() - wall


def wrist_above(out: Path) -> tuple[float, float, dict]:
    """(fraction of the content window, fraction between the ramps) with the right wrist above the shoulder."""
    m = json.loads((out / SUMMARY).read_text())["pedestrians"][0]
    arrays, _ = read_npz(out / m["folder"] / "sim.npz")
    jp = arrays["joint_pos"]
    above = jp[:, SKELETON.index("R_Wrist"), 2] > jp[:, SKELETON.index("R_Shoulder"), 2]
    c = m["content"][0]
    t = np.arange(len(above)) / 30.0
    window = (t >= c["start"] - 1e-9) & (t < c["end"] - 1e-9)
    full = (t >= c["start"] + c["blend"]) & (t <= c["end"] - c["blend"])
    return float(above[window].mean()), float(above[full].mean()), m


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--controller", default=None, help="simulate.controller (default: the config's)")
    ap.add_argument("--out", type=Path, default=ROOT / "runs" / "bench_animate")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    args.out.mkdir(parents=True, exist_ok=True)
    name = args.controller or "config"

    cpu, wall = animate(WAVE, args.out / f"wave_{name}", args.controller)
    window, full, m = wrist_above(args.out / f"wave_{name}")
    print(f"wave_at_car ({name}): wrist above shoulder {100 * window:.0f} % of the content window "
          f"({100 * full:.0f} % between the ramps; goal >= {100 * GOAL['above']:.0f} %), trajectory error "
          f"{m['trajectory_error_m']:.3f} m (goal <= {GOAL['trajectory_error_m']}), falls {m['falls']} (goal 0), "
          f"arm tracking error {m['content'][0]['tracking_error_mm']:.0f} mm; {cpu:.1f} CPU s, {wall:.1f} s wall "
          f"for {m['duration_s']:.1f} s")

    spec = args.out / "ten_s.yaml"
    spec.write_text(TEN_S)
    cpu, wall = animate(spec, args.out / f"ten_s_{name}", args.controller)
    window, _, m = wrist_above(args.out / f"ten_s_{name}")
    print(f"10 s single pedestrian ({name}): {wall:.1f} s wall, {cpu:.1f} CPU s (goal <= {GOAL['seconds_10s']:.0f} s); "
          f"simulation {m['cpu_s']:.1f} CPU s ({m['cpu_s_per_sim_s']:.2f} per simulated s); falls {m['falls']}, "
          f"trajectory error {m['trajectory_error_m']:.3f} m, wrist above shoulder {100 * window:.0f} % of the window")


if __name__ == "__main__":
    main()
