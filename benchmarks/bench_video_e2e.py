"""Issue 26's end-to-end timing goal: `pacerplus import-video` + `pacerplus run` on a 30 s 1280x720 video
with 5 people in <= 15 minutes.

Makes the video (pacerplus.video.synthetic: the `benchmark` preset's flat street, the ego held still,
its FRONT camera at 30 fps; five people: two crossing the road and each other, two along the
sidewalks, one standing with a phone), then times, each as the user would type it:

    pacerplus import-video VIDEO --out OUT/log --fov 49.8        (height and pitch estimated)
    pacerplus run OUT/log --out OUT/run_<controller> --cores N --config OUT/<controller>.yaml

for each `--controllers` entry (a YAML {simulate: {controller: NAME}}; after the first run, the next
one starts from a copy of the first run folder, so only simulate and what follows it rerun: the
earlier stages' times are the first run's). Prints wall and CPU seconds (this process's children)
per command, per stage from the run's Snakemake benchmark files (RUN/benchmarks/<segment>/...tsv:
`s` and `cpu_time`), the people found and how well (scored against the video's truth), falls per
controller (rising edges of sim.npz `fall`) and the report's table. Writes OUT/e2e.json.

    python benchmarks/bench_video_e2e.py [--out runs/video30] [--controllers guarded,policy] [--cores 2]
                                         [--duration 30] [--reuse-video]
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import resource
import shutil
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")

WIDTH, HEIGHT, FPS = 1280, 720, 30.0


def people():
    """Five pedestrians (world x along the ego's view, y left; the FRONT camera at x 1.55, y -1.75)."""
    from pacerplus.synth.presets import SIDEWALK_Y
    from pacerplus.synth.spec import PedestrianSpec as P

    return (
        P("ped_0", ((12.0, -SIDEWALK_Y), (28.0, -SIDEWALK_Y), (12.0, -SIDEWALK_Y)), speed=1.1, palette_seed=11),
        P("ped_1", ((16.0, -5.0), (16.0, 4.5), (16.0, -5.0), (16.0, 4.5)), speed=1.2, palette_seed=12),
        P("ped_2", ((34.0, SIDEWALK_Y), (22.0, SIDEWALK_Y), (34.0, SIDEWALK_Y)), speed=1.0, palette_seed=13),
        P("ped_3", ((20.0, -6.0), (24.0, 5.0), (20.0, -6.0)), speed=1.4, stops=((5.0, 3.0),), palette_seed=14),
        P("ped_4", ((13.0, -4.0), (13.0, -3.5)), speed=0.0, style="stand",
          gestures=(("phone", 2.0, 12.0), ("wave", 15.0, 20.0)), palette_seed=15),
    )


def make_video(out: Path, duration: float):
    from pacerplus.synth.presets import preset_scenarios
    from pacerplus.video.synthetic import render_video, still_camera

    base = next(s for s in preset_scenarios("benchmark", 0) if s.name == "walk_flat")
    sc = replace(still_camera(base, WIDTH, HEIGHT, duration=duration), name="video30", pedestrians=people())
    return render_video(sc, out, fps=FPS)


def timed(cmd: list[str], log: Path) -> tuple[float, float, int]:
    """(wall s, CPU s of the command and everything it waited for, exit code)."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    tic = time.perf_counter()
    with open(log, "w") as f:
        rc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - tic
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), rc


def stage_times(run: Path) -> dict[str, tuple[float, float, int]]:
    """Per stage: (wall s summed over its jobs, CPU s summed, jobs) from the Snakemake benchmark files."""
    out: dict[str, list[float]] = defaultdict(lambda: [0.0, 0.0, 0])
    for tsv in sorted((run / "benchmarks").rglob("*.tsv")):
        rows = tsv.read_text().strip().splitlines()
        head, last = rows[0].split("\t"), rows[-1].split("\t")
        stage = tsv.parent.name if tsv.parent.parent.name != "benchmarks" else tsv.stem
        rec = out[stage]
        rec[0] += float(last[head.index("s")])
        rec[1] += float(last[head.index("cpu_time")])
        rec[2] += 1
    return {k: (v[0], v[1], int(v[2])) for k, v in out.items()}


def falls(run: Path) -> dict[str, dict[str, int]]:
    """Per simulate variant: fall events (rising edges of the fall flag) over all pedestrians, and frames."""
    out: dict[str, dict[str, int]] = defaultdict(lambda: {"falls": 0, "fall_frames": 0, "frames": 0, "pedestrians": 0})
    for npz in sorted(run.glob("*/simulate/*/*/sim.npz")):
        fall = np.load(npz, allow_pickle=True)["fall"].astype(bool).reshape(-1)
        rec = out[npz.parent.name]
        rec["falls"] += int(fall[0]) + int(np.count_nonzero(fall[1:] & ~fall[:-1]))
        rec["fall_frames"] += int(fall.sum())
        rec["frames"] += len(fall)
        rec["pedestrians"] += 1
    return dict(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=Path("runs/video30"))
    ap.add_argument("--controllers", default="guarded,policy")
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--duration", type=float, default=30.0)
    ap.add_argument("--reuse-video", action="store_true", help="keep OUT/video30.mp4 and OUT/log from an earlier run")
    args = ap.parse_args()
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    exe = str(Path(sys.executable).with_name("pacerplus"))
    video, log, truth_file = out / "video30.mp4", out / "log", out / "truth.pkl"
    res: dict = {"video": str(video), "size": [WIDTH, HEIGHT], "fps": FPS, "duration_s": args.duration}

    from pacerplus.video.score import RANGE_BINS, score_log

    if not (args.reuse_video and video.exists() and truth_file.exists()):
        tic, c0 = time.perf_counter(), time.process_time()
        truth = make_video(video, args.duration)
        truth_file.write_bytes(pickle.dumps(truth))
        res["render_s"] = [time.perf_counter() - tic, time.process_time() - c0]
        print(f"video: {video} ({WIDTH}x{HEIGHT}, {FPS:g} fps, {args.duration:g} s, {len(truth.ped_ids)} people) "
              f"rendered in {res['render_s'][0]:.0f} s wall, {res['render_s'][1]:.0f} s CPU", flush=True)
    truth = pickle.loads(truth_file.read_bytes())
    fov = float(np.degrees(truth.camera.hfov))

    if not (args.reuse_video and (log / "video_import").is_dir()):
        shutil.rmtree(log, ignore_errors=True)
        cmd = [exe, "import-video", str(video), "--out", str(log), "--fov", f"{fov:.1f}"]
        wall, cpu, rc = timed(cmd, out / "import.log")
        if rc:
            sys.exit(f"import-video failed ({rc}): see {out / 'import.log'}")
        res["import"] = {"cmd": " ".join(cmd[1:]), "wall_s": wall, "cpu_s": cpu}
        print(f"import-video: {wall:.0f} s wall, {cpu:.0f} s CPU  ({' '.join(cmd[1:])})", flush=True)
    meta = json.loads(next((log / "video_import").glob("*.json")).read_text())
    segment = meta["segment"]
    sco = score_log(log, segment, truth)
    res["people"] = {"truth": len(truth.ped_ids), "tracks": len(meta["tracks"]),
                     "tracked_share": sco.tracked / max(sco.visible, 1), "visible": sco.visible,
                     "id_switches": sco.switches,
                     "ground_error_median_m": {f"{lo:g}-{hi:g}": sco.error_at(lo, hi)[0] for lo, hi in RANGE_BINS},
                     "camera_estimated": [meta["camera"]["height_m"], meta["camera"]["pitch_deg"]],
                     "camera_true": [truth.camera.position[2], float(np.degrees(truth.camera.pitch))]}
    p = res["people"]
    print(f"people: {p['tracks']} tracks for {p['truth']} people; {100 * p['tracked_share']:.1f} % of {sco.visible} "
          f"visible pedestrian-frames tracked, {sco.switches} identity switches; camera estimated "
          f"{p['camera_estimated'][0]:.2f} m / {p['camera_estimated'][1]:.1f} deg (true {p['camera_true'][0]:.2f} m / "
          f"{p['camera_true'][1]:.1f} deg); median ground error "
          + ", ".join(f"{k} m: {v:.2f}" for k, v in p["ground_error_median_m"].items()), flush=True)

    first: Path | None = None
    res["runs"] = {}
    for ctrl in [c for c in args.controllers.split(",") if c]:
        cfg = out / f"{ctrl}.yaml"
        cfg.write_text(f"simulate:\n  controller: {ctrl}\n")
        run = out / f"run_{ctrl}"
        shutil.rmtree(run, ignore_errors=True)
        if first is not None:  # the stages before simulate are the same: start from the first run's folder
            shutil.copytree(first, run, symlinks=True)
        cmd = [exe, "run", str(log), "--out", str(run), "--cores", str(args.cores), "--config", str(cfg)]
        wall, cpu, rc = timed(cmd, out / f"run_{ctrl}.log")
        stages = stage_times(run)
        fl = falls(run)
        table = next(run.glob("*/evaluate/table.md"), None)
        res["runs"][ctrl] = {"cmd": " ".join(cmd[1:]), "rc": rc, "wall_s": wall, "cpu_s": cpu,
                             "reused_upstream_from": str(first) if first else None, "stages": stages, "falls": fl,
                             "table": table.read_text() if table else None}
        print(f"\nrun ({ctrl}): rc {rc}, {wall:.0f} s wall, {cpu:.0f} s CPU  ({' '.join(cmd[1:])})"
              + (f"  [stages before simulate reused from {first}]" if first else ""))
        for stage, (s, c, n) in stages.items():
            print(f"  {stage:10s} {n:3d} job(s)  {s:7.0f} s wall  {c:7.0f} s CPU")
        for variant, f in fl.items():
            print(f"  simulate {variant}: {f['falls']} falls ({f['fall_frames']} fall frames of {f['frames']}, "
                  f"{f['pedestrians']} pedestrians)")
        if table:
            print(table.read_text())
        first = first or run
    (out / "e2e.json").write_text(json.dumps(res, indent=1, default=float))


if __name__ == "__main__":
    main()
