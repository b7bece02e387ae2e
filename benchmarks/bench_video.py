"""Issue 26's goals for `pacerplus import-video`: the synthetic `benchmark` preset, each scenario's FRONT
camera rendered as a still 30 fps video (pacerplus.video.synthetic), imported, scored against the truth
(pacerplus.video.score): share of visible pedestrian-frames tracked (goal >= 95 %), identity switches per
tracked frame (goal <= 5 %), ground-plane position error by range (goal <= 0.3 m at 20 m, the 15-25 m bin).

The camera is given (--camera-height / --pitch = the synthetic mount) for the goal figures; with
--estimate-camera the importer fits height and pitch to the people instead (printed beside them).

    python benchmarks/bench_video.py [--width 1280 --height 720] [--only a,b] [--estimate-camera] [--looks flat]
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=720)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", default=None, help="comma-separated scenario names")
    ap.add_argument("--estimate-camera", action="store_true", help="also import with height/pitch estimated")
    ap.add_argument("--looks", choices=("preset", "flat"), default="preset",
                    help="preset: each pedestrian's own body and clothing as the preset draws them; flat: every one "
                         "the mean skeleton in flat colours (the renders before the preset's honest people)")
    ap.add_argument("--keep", type=Path, default=None, help="keep videos and logs under this folder")
    args = ap.parse_args()

    from pacerplus.core.errors import InputError
    from pacerplus.synth.presets import preset_scenarios
    from pacerplus.video.importer import ImportOptions, import_video
    from pacerplus.video.score import RANGE_BINS, Score, score_log
    from pacerplus.video.synthetic import render_video, still_camera

    scenarios = preset_scenarios("benchmark", args.seed)
    if args.only:
        scenarios = [s for s in scenarios if s.name in args.only.split(",")]
    work = args.keep or Path(tempfile.mkdtemp(prefix="bench_video_"))
    total, total_est = Score(), Score()
    secs = 0.0
    frames = 0
    if args.looks == "flat":
        scenarios = [replace(sc, textured_clothing=False) for sc in scenarios]
    own = args.looks == "preset"
    looks = sorted({str(sc.textured_clothing) for sc in scenarios})
    print(f"rendering (--looks {args.looks}): {'own bodies' if own else 'mean-skeleton people'}, textured clothing "
          f"{'/'.join(looks)}, {args.width}x{args.height}")
    print(f"{'scenario':20s} {'visible':>7s} {'tracked':>7s} {'idsw':>4s} {'med err m':>9s} {'est h/pitch':>14s} {'s':>5s}")
    for sc in scenarios:
        s = still_camera(sc, args.width, args.height)
        video = work / f"{sc.name}.mp4"
        truth = render_video(s, video, own_bodies=own)
        cam = truth.camera
        opts = ImportOptions(fov=float(np.degrees(cam.hfov)), camera_height=cam.position[2], pitch=float(np.degrees(cam.pitch)))
        log = work / f"log_{sc.name}"
        shutil.rmtree(log, ignore_errors=True)
        tic = time.perf_counter()
        try:
            res = import_video(video, log, opts, say=lambda _: None)
        except InputError as exc:  # e.g. no person found: every visible frame counts as missed
            print(f"{sc.name:20s} {int(truth.visible.sum()):7d} {0:7d}    - {exc}")
            total.add(Score(visible=int(truth.visible.sum())))
            continue
        secs += time.perf_counter() - tic
        frames += res.frames
        sco = score_log(log, res.segment, truth)
        total.add(sco)
        est_txt = ""
        if args.estimate_camera:
            log2 = work / f"log_{sc.name}_est"
            shutil.rmtree(log2, ignore_errors=True)
            res2 = import_video(video, log2, ImportOptions(fov=float(np.degrees(cam.hfov))), say=lambda _: None)
            total_est.add(score_log(log2, res2.segment, truth))
            est_txt = f"{res2.camera.mount_height:.2f}/{np.degrees(res2.camera.pitch):.1f}"
        med = np.median([e for _, e in sco.errors]) if sco.errors else float("nan")
        print(f"{sc.name:20s} {sco.visible:7d} {sco.tracked:7d} {sco.switches:4d} {med:9.2f} {est_txt:>14s} "
              f"{time.perf_counter() - tic:5.0f}", flush=True)
    print()
    print(f"tracked: {100 * total.tracked / max(total.visible, 1):.1f} % of {total.visible} visible pedestrian-frames "
          f"(goal >= 95 %)")
    print(f"identity switches: {total.switches} = {100 * total.switches / max(total.tracked, 1):.2f} % of tracked frames "
          f"(goal <= 5 %)")
    for lo, hi in RANGE_BINS:
        med, mean, n = total.error_at(lo, hi)
        line = f"ground error {lo:4.0f}-{hi:<4.0f} m: median {med:.2f} m, mean {mean:.2f} m ({n} frames)"
        if args.estimate_camera:
            m2, a2, n2 = total_est.error_at(lo, hi)
            line += f"; camera estimated: median {m2:.2f} m, mean {a2:.2f} m ({n2})"
        print(line + ("  (goal <= 0.3 m at 20 m)" if lo == 15.0 else ""))
    print(f"import: {frames} frames in {secs:.0f} s ({secs / max(frames, 1):.2f} s/frame, {args.width}x{args.height})")
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
