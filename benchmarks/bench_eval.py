"""Evaluate and report speed on a made-up run (prints figures; asserts nothing).

    python benchmarks/bench_eval.py                  # 4 pedestrians x 10 s, video 2 s per pedestrian
    python benchmarks/bench_eval.py --peds 8 --seconds 20 --video-seconds 5

The run: per pedestrian a rest pose gliding at 1.2 m/s as ground truth, a reference with 3 cm
Gaussian joint noise, a mask dropping the left arm for a third of the time, and two "simulations"
(ground truth + 1 cm noise, ground truth 2 cm sunk). Prints seconds for the evaluate stage, the
report without video, and the video per rendered frame (three panels, MuJoCo + ffmpeg).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "osmesa")

import numpy as np  # noqa: E402

from pacerplus.core.artefacts import write_npz  # noqa: E402
from pacerplus.core.config import load_config  # noqa: E402
from pacerplus.core.heightgrid import HeightGrid  # noqa: E402
from pacerplus.body.humanoid import qpos_from_frame  # noqa: E402
from pacerplus.motion.clip import MotionClip  # noqa: E402
from pacerplus.body.skeleton import SKELETON  # noqa: E402
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage  # noqa: E402

SEG = "bench_segment"


def make_run(root: Path, peds: int, seconds: float, seed: int = 0) -> tuple[Path, Path]:
    rng = np.random.default_rng(seed)
    log, run = root / "log", root / "run"
    T = int(seconds * 30)
    HeightGrid.flat((0.6 * seconds, 0.0), 1.4 * seconds + 4, 0.05).save(run / SEG / "terrain" / "heightgrid.npz")
    arm = SKELETON.parts["left_arm"]
    for p in range(peds):
        ped = f"ped_{p}"
        lq = np.zeros((T, 24, 4))
        lq[..., 0] = 1.0
        root_pos = np.stack([0.04 * np.arange(T), np.full(T, 1.5 * p), np.full(T, 0.8977)], axis=1)
        gt = MotionClip(root_pos, lq, t0=1.0)
        gt.save(log / "ground_truth" / SEG / "pedestrians" / f"{ped}.npz")
        ref = MotionClip(root_pos + rng.normal(0, 0.03, (T, 3)), lq, t0=1.0)
        conf = np.full((T, 24), 0.9)
        conf[T // 3 : 2 * T // 3][:, arm] = 0.1
        write_npz(run / SEG / "pose3d" / ped / "reference.npz", meta=ref.to_meta(),
                  root_pos=ref.root_pos, local_quat=ref.local_quat, conf=conf)
        write_npz(run / SEG / "masks" / ped / "mask.npz", meta={"fps": 30.0}, mask=conf > 0.5, t=gt.times)
        joints = gt.joint_positions()
        for variant, shift in (("full", rng.normal(0, 0.01, (T, 1, 3))), ("masked", np.array([0, 0, -0.02]))):
            write_npz(run / SEG / "simulate" / ped / variant / "sim.npz", qpos=qpos_from_frame(root_pos, lq),
                      joint_pos=joints + shift, fall=np.zeros(T, bool), t=gt.times)
    return log, run


def timed(stage: str, config: dict, log: Path, run: Path) -> float:
    start = time.perf_counter()
    run_stage(StageContext(stage, config, log, run, SEG))
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--peds", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--video-seconds", type=float, default=2.0)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log, run = make_run(Path(tmp), args.peds, args.seconds)
        base = load_config()
        t_eval = timed("evaluate", base, log, run)
        no_video = load_config(None, {"report": {"video": False}})
        t_page = timed("report", no_video, log, run)
        video = load_config(None, {"report": {"max_video_seconds": args.video_seconds}})
        t_video = timed("report", video, log, run) - t_page
        frames = args.peds * int(round(args.video_seconds * 30))
        html = (run / SEG / "report" / "index.html").stat().st_size
    print(f"pedestrians {args.peds}, {args.seconds:.0f} s each at 30 Hz, 4 rows x 3 joint sets")
    print(f"evaluate stage:          {t_eval:7.2f} s  ({t_eval / args.peds:.2f} s per pedestrian)")
    print(f"report page (no video):  {t_page:7.2f} s  (index.html {html / 1e6:.2f} MB)")
    print(f"video: {frames} frames   {t_video:7.2f} s  ({frames / max(t_video, 1e-9):.1f} frames/s, "
          f"3 panels {base['report']['panel_width']}x{base['report']['panel_height']})")


if __name__ == "__main__":
    main()
