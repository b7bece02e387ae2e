"""Accuracy and speed of the keypoints and pose3d stages on a synthetic log with ground truth.

    python benchmarks/bench_perception.py --log DIR [--run RUN] [--segments N]
    python benchmarks/bench_perception.py --generate DIR   # writes the `benchmark` preset (seed 0) first

Prints, per segment and overall:
  PCK@0.1   2D keypoints within 0.1 x box height of the projected ground-truth joints, visible joints
  conf vis / occ, AUC   mean confidence of visible vs occluded joints (chosen camera) and the ROC AUC
                        of confidence as a visible-vs-occluded score (0.5 = no separation)
  MPJPE / G-MPJPE (mm)  pose3d reference vs ground truth at 30 Hz, visible joints (root-relative / world)
and the model's crops per second (1 and 2 onnxruntime threads). Never asserts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

from pacerplus.core.artefacts import read_json, read_npz, read_parquet  # noqa: E402
from pacerplus.core.config import load_config  # noqa: E402
from pacerplus.motion.clip import MotionClip  # noqa: E402
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage  # noqa: E402
from pacerplus.io.waymo.reader import list_segments  # noqa: E402
from pacerplus.io.waymo.schema import CAMERA_NAMES  # noqa: E402
from pacerplus.stages.keypoints.facing import project  # noqa: E402
from pacerplus.core.resources import job_threads  # noqa: E402
from pacerplus.core.settings import from_section  # noqa: E402
from pacerplus.stages.keypoints.predict import KeypointEstimator  # noqa: E402
from pacerplus.stages.keypoints.settings import KeypointsSettings  # noqa: E402


def generate(out: Path, seed: int = 0) -> None:
    from pacerplus.synth.generate import generate_segment
    from pacerplus.synth.presets import preset_scenarios, segment_name

    for sc in preset_scenarios("benchmark", seed):
        seg = segment_name("benchmark", sc, seed)
        if not (out / "ground_truth" / seg / "scene.json").exists():
            tic = time.perf_counter()
            generate_segment(sc, seg, out, seed)
            print(f"generated {seg} in {time.perf_counter() - tic:.1f} s", flush=True)


def run_stages(log: Path, run: Path, seg: str, config: dict, reuse: bool) -> list[str]:
    if not (reuse and (run / seg / "ingest" / "segment.json").exists()):
        run_stage(StageContext("ingest", config, log, run, seg))
    peds = read_json(run / seg / "ingest" / "segment.json")["pedestrians"]
    for p in peds:
        for stage, out in (("keypoints", "keypoints.npz"), ("pose3d", "reference.npz")):
            if not (reuse and (run / seg / stage / p / out).exists()):
                run_stage(StageContext(stage, config, log, run, seg, pedestrian=p))
    return peds


def auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """ROC AUC of scores: P(score of a positive > score of a negative), ties count half."""
    from scipy.stats import mannwhitneyu

    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    return float(mannwhitneyu(pos, neg).statistic / (len(pos) * len(neg)))


def interp_joints(clip_t: np.ndarray, joints: np.ndarray, t: np.ndarray) -> np.ndarray:
    flat = joints.reshape(len(clip_t), -1)
    return np.stack([np.interp(t, clip_t, flat[:, k]) for k in range(flat.shape[1])], 1).reshape(len(t), *joints.shape[1:])


def evaluate_pedestrian(log: Path, run: Path, seg: str, ped: str) -> dict[str, np.ndarray]:
    ingest = run / seg / "ingest"
    shift = np.asarray(read_json(ingest / "segment.json")["origin_shift"], float)
    cams = {int(c["camera_name"]): c for c in read_json(ingest / "cameras.json")["cameras"]}
    ego = read_parquet(ingest / "ego_poses.parquet", ["frame_index", "world_from_vehicle"])
    wfv = {int(f): np.asarray(m, float).reshape(4, 4) for f, m in
           zip(ego.column("frame_index").to_pylist(), ego.column("world_from_vehicle").to_pylist())}
    truth = log / "ground_truth" / seg
    gt = MotionClip.load(truth / "pedestrians" / f"{ped}.npz")
    gt_joints = gt.joint_positions() - shift
    vis, vmeta = read_npz(truth / "visibility" / f"{ped}.npz")
    vis_cam = {str(n): i for i, n in enumerate(vmeta["camera_names"])}
    vis_row = {int(ts): i for i, ts in enumerate(vis["timestamp_micros"])}
    kp, _ = read_npz(run / seg / "keypoints" / ped / "keypoints.npz")

    err, height, visible, conf = [], [], [], []
    for f in range(len(kp["timestamp_micros"])):
        cam = int(kp["camera"][f])
        ts = int(kp["timestamp_micros"][f])
        if cam < 0 or ts not in vis_row:
            continue
        j = interp_joints(gt.times, gt_joints, np.array([ts / 1e6]))[0]
        uv = project(j, wfv[int(kp["frame_index"][f])], np.asarray(cams[cam]["vehicle_from_camera"], float),
                     np.asarray(cams[cam]["intrinsic_vector"], float))
        err.append(np.linalg.norm(kp["uv"][f] - uv, axis=-1))
        box = kp["box"][f]
        height.append(np.full(24, box[3] - box[1]))
        visible.append(vis["visible"][vis_row[ts], vis_cam[CAMERA_NAMES[cam]]])
        conf.append(kp["conf"][f])
    out = {k: np.array(v).reshape(-1) for k, v in
           (("err", err), ("height", height), ("visible", visible), ("conf", conf))}

    # pose3d vs ground truth at 30 Hz, joints visible in the chosen camera of the nearest log frame.
    ref, _ = read_npz(run / seg / "pose3d" / ped / "reference.npz")
    t = ref["t"]
    pred = ref["joint_pos"].astype(np.float64)
    g = interp_joints(gt.times, gt_joints, t)
    log_t = kp["timestamp_micros"] / 1e6
    near = np.abs(t[:, None] - log_t[None]).argmin(1)
    vis30 = np.zeros((len(t), 24), bool)
    for k, f in enumerate(near):
        cam, ts = int(kp["camera"][f]), int(kp["timestamp_micros"][f])
        if cam >= 0 and ts in vis_row:
            vis30[k] = vis["visible"][vis_row[ts], vis_cam[CAMERA_NAMES[cam]]]
    inside = (t >= gt.times[0]) & (t <= gt.times[-1])
    vis30 &= inside[:, None]
    rel = np.linalg.norm((pred - pred[:, :1]) - (g - g[:, :1]), axis=-1)
    world = np.linalg.norm(pred - g, axis=-1)
    out["mpjpe"] = rel[vis30]
    out["gmpjpe"] = world[vis30]
    return out


def summary(name: str, m: dict[str, np.ndarray]) -> str:
    v = m["visible"].astype(bool)
    pck = float((m["err"][v] < 0.1 * m["height"][v]).mean()) if v.any() else float("nan")
    cv = float(m["conf"][v].mean()) if v.any() else float("nan")
    co = float(m["conf"][~v].mean()) if (~v).any() else float("nan")
    a = auc(m["conf"][v], m["conf"][~v])
    mp = 1000 * float(m["mpjpe"].mean()) if len(m["mpjpe"]) else float("nan")
    gm = 1000 * float(m["gmpjpe"].mean()) if len(m["gmpjpe"]) else float("nan")
    return (f"{name:44s} {pck:7.3f} {cv:8.3f} {co:8.3f} {a:6.3f} {mp:8.1f} {gm:8.1f} "
            f"{int(v.sum()):6d} {int((~v).sum()):6d}")


def crops_per_second(config: dict, n: int = 24) -> str:
    out = []
    for threads in (1, 2):
        capped = job_threads({**config, "keypoints": {**config["keypoints"], "threads": threads}}, "keypoints")
        est = KeypointEstimator.from_settings(from_section(KeypointsSettings, config["keypoints"], "keypoints"), capped)
        w, h = est.model.input_size
        crops = np.random.default_rng(0).integers(0, 255, (n, h, w, 3), dtype=np.uint8)
        est.model.infer(crops[:2])
        tic = time.perf_counter()
        est.model.infer(crops)
        out.append(f"{n / (time.perf_counter() - tic):.1f} crops/s ({threads} thread{'s' if threads > 1 else ''})")
    return ", ".join(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, help="a synthetic log folder (with ground_truth/)")
    ap.add_argument("--generate", type=Path, help="write the benchmark preset (seed 0) here first, then use it")
    ap.add_argument("--run", type=Path, default=None, help="run folder (default: LOG/../perception_run)")
    ap.add_argument("--segments", type=int, default=0, help="only the first N segments (0 = all)")
    ap.add_argument("--reuse", action="store_true", help="keep stage outputs already in the run folder")
    ap.add_argument("--config", type=Path, default=None)
    args = ap.parse_args()
    log = args.generate or args.log
    if log is None:
        ap.error("give --log or --generate")
    if args.generate:
        generate(args.generate)
    config = load_config(args.config)
    run = args.run or log.parent / f"{log.name}_perception_run"
    segments = list_segments(log)
    if args.segments:
        segments = segments[: args.segments]
    print(f"{'segment/pedestrian':44s} {'PCK@0.1':>7s} {'conf vis':>8s} {'conf occ':>8s} {'AUC':>6s} "
          f"{'MPJPE':>8s} {'G-MPJPE':>8s} {'n vis':>6s} {'n occ':>6s}")
    total: dict[str, list[np.ndarray]] = {}
    tic = time.perf_counter()
    for seg in segments:
        for ped in run_stages(log, run, seg, config, args.reuse):
            m = evaluate_pedestrian(log, run, seg, ped)
            print(summary(f"{seg.replace('synth_benchmark_', '')[:34]}/{ped}", m), flush=True)
            for k, v in m.items():
                total.setdefault(k, []).append(v)
    allm = {k: np.concatenate(v) for k, v in total.items()}
    print(summary("ALL (joints pooled)", allm))
    print(f"stages wall time: {time.perf_counter() - tic:.1f} s for {len(segments)} segments")
    print("keypoint model speed:", crops_per_second(config))
    return 0


if __name__ == "__main__":
    sys.exit(main())
