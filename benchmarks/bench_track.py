"""`pacerplus track` on a 10 s walking BVH, against issue 25's goal (prints figures; asserts nothing).

    python benchmarks/bench_track.py                          # the config's controller (speed), into runs/bench_track
    python benchmarks/bench_track.py --controller speed policy guarded
    python benchmarks/bench_track.py --unit cm --leg 1.1      # the same walk as a cm BVH of a body with 10 % longer legs

The BVH is made by the commands a user would run: `pacerplus motion generate SPEC -o walk.npz` (SPEC
below: 1.3 m/s, straight for 7 m, then a gentle 20-degree turn, 10 s, seed 0) and `pacerplus motion
convert walk.npz -o walk.bvh`; `--unit` / `--leg` then rewrite the BVH's lengths (offsets and root
path) so the loader has to retarget it. Each controller is one `pacerplus track walk.bvh --out
DIR/CONTROLLER` in a child process: its metrics.json (falls, MPJPE, G-MPJPE, FS, FL against the
input), the child's CPU and wall seconds, and the check that the BVH it writes reloads within 1 mm
of sim.npz's joint positions and that the MP4 has a frame per simulated frame.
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

from pacerplus.core.catalogue import TRACK_METRICS

SPEC = "path: [[0, 0], [7, 0], [13.6, 2.4]]\nspeed: 1.3\nduration: 10\nseed: 0\n"
GOAL = {"falls": 0, "mpjpe_mm": 40.0, "fs_mm": 3.0}  # issue 25 item 2
UNITS = {"m": 1.0, "cm": 100.0, "mm": 1000.0}


def pacerplus(*args: str) -> tuple[float, float]:
    """Run the CLI in a child process; (CPU s, wall s) of that child."""
    before, wall = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    subprocess.run([str(Path(sys.executable).with_name("pacerplus")), *args], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime, time.perf_counter() - wall


def rescale_bvh(path: Path, factor: float, leg: float) -> None:
    """Every length x `factor` (a unit); the leg bones and the root path also x `leg` (a taller body's strides)."""
    lines, joint = [], ""
    for row in path.read_text().splitlines():
        head = row.split()
        if head and head[0] in ("ROOT", "JOINT", "End"):
            joint = head[-1]
        if head and head[0] == "OFFSET":
            k = factor * (leg if joint.split("_")[-1] in ("Knee", "Ankle") else 1.0)
            row = row[: row.index("OFFSET")] + "OFFSET " + " ".join(f"{k * float(v):.6f}" for v in head[1:])
        elif len(head) > 6 and head[0][0] in "-0123456789":
            row = " ".join([f"{factor * leg * float(v):.6f}" for v in head[:3]] + head[3:])
        lines.append(row)
    path.write_text("\n".join(lines) + "\n")


def checks(out: Path) -> str:
    """The BVH against sim.npz's joint positions, the MP4's frames against sim.npz's."""
    import imageio.v2 as imageio

    from pacerplus.core.artefacts import read_npz
    from pacerplus.core.catalogue import TRACK_BVH, TRACK_SIM, TRACK_VIDEO
    from pacerplus.motion.bvh import load_bvh

    arrays, _ = read_npz(out / TRACK_SIM)
    err = np.linalg.norm(load_bvh(out / TRACK_BVH, fps=None).joint_positions() - arrays["joint_pos"], axis=-1)
    video = imageio.get_reader(out / TRACK_VIDEO)
    h, w = video.get_data(0).shape[:2]
    frames = video.count_frames()
    video.close()
    return f"BVH vs sim.npz max {1000 * err.max():.3f} mm; MP4 {w}x{h}, {frames} frames for {len(arrays['t'])}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("runs/bench_track"), help="folder for the BVH and one track folder per controller")
    ap.add_argument("--controller", nargs="+", default=[None], help="pd | speed | policy | guarded (default: the config's)")
    ap.add_argument("--unit", choices=sorted(UNITS), default="m", help="the BVH's length unit")
    ap.add_argument("--leg", type=float, default=1.0, help="the BVH body's leg bones (and strides) x this")
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "walk.yaml").write_text(SPEC)
    bvh = args.out / f"walk_{args.unit}_{args.leg:g}.bvh"
    pacerplus("motion", "generate", str(args.out / "walk.yaml"), "-o", str(args.out / "walk.npz"))
    pacerplus("motion", "convert", str(args.out / "walk.npz"), "-o", str(bvh))
    if args.unit != "m" or args.leg != 1.0:
        rescale_bvh(bvh, UNITS[args.unit], args.leg)
    head = ("controller", "falls", "MPJPE", "G-MPJPE", "FS", "FL", "accel", "sim CPU s/s", "CPU s", "wall s", "goal")
    rows = [f"# bench_track: {bvh} (10 s, 1.3 m/s, a 20-degree turn); goal: {GOAL['falls']} falls, MPJPE <= {GOAL['mpjpe_mm']:g} mm, "
            f"FS <= {GOAL['fs_mm']:g} mm/frame", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    notes = []
    for controller in args.controller:
        out = args.out / (controller or "default")
        cpu, wall = pacerplus("track", str(bvh), "--out", str(out), "--force", *(["--controller", controller] if controller else []))
        m = json.loads((out / TRACK_METRICS).read_text())
        a = m["all"]
        met = m["falls"] <= GOAL["falls"] and a["mpjpe_mm"] <= GOAL["mpjpe_mm"] and a["fs_mm"] <= GOAL["fs_mm"]
        rows.append(f"| {m['controller']} | {m['falls']} | {a['mpjpe_mm']:.1f} | {a['g_mpjpe_mm']:.1f} | {a['fs_mm']:.2f} | {a['fl_mm']:.2f} | "
                    f"{a['accel_mm']:.2f} | {m['cpu_s_per_sim_s']:.2f} | {cpu:.0f} | {wall:.0f} | {'met' if met else 'missed'} |")
        notes.append(f"# {m['controller']}: {checks(out)}; retarget fit x{m['retarget']['fit']:.3f}, "
                     f"ground offset {1000 * m['retarget']['ground_offset_m']:+.1f} mm")
    print("\n".join(rows + notes))


if __name__ == "__main__":
    main()
