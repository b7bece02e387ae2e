"""Accuracy and cost of the kinematic reference (keypoints + pose3d) on a synthetic log with ground
truth, for several pose3d evidence modes side by side.

    python benchmarks/bench_perception.py --log DIR [--run RUN] [--segments N] [--modes best all ...]
    python benchmarks/bench_perception.py --generate DIR   # writes the `benchmark` preset (seed 0) first

ingest, terrain and keypoints (keypoints.cameras=all: the per-frame best-view arrays are those of
cameras=best) run once into RUN/shared; pose3d runs once per mode into RUN/<mode> (the shared
stages linked in):
  best        pose3d as the defaults: the best camera per frame, no LiDAR (today's reference)
  all         pose3d.views=all: every camera's 2D and 3D keypoints
  all_lidar   + pose3d.lidar=100 (the returns on the pedestrian pulled onto the body), root_xy and
              root_z=fit (the root where the fit puts the pelvis), foot_prior=0.1 (flat feet)
  all_lidar_scale  + pose3d.body_scale: the skeleton scaled to the pedestrian's box height
              (and pose3d.lidar_confidence=0.6, which changes confidences only)
  all_lidar_scale_box  + pose3d.box=1: the posed body's tight box pulled onto the labelled 3D box

Prints, per segment: MPJPE / G-MPJPE / PA-MPJPE (mm) of the reference vs ground truth at 30 Hz on
the joints visible in the chosen camera of the nearest log frame (root-relative / world /
per-frame Procrustes-aligned), per mode; pooled over all joint-frames; then pose3d CPU seconds per
pedestrian-second per mode, and for the best-view keypoints PCK@0.1, confidence of visible vs
occluded joints and its ROC AUC. Never asserts.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

from pacerplus.core.artefacts import read_json, read_npz, read_parquet  # noqa: E402
from pacerplus.core.catalogue import ground_truth_clip_path, read_ground_truth_joints  # noqa: E402
from pacerplus.core.config import deep_merge, load_config  # noqa: E402
from pacerplus.core.stage import StageContext  # noqa: E402
from pacerplus.io.waymo.reader import list_segments  # noqa: E402
from pacerplus.io.waymo.schema import CAMERA_NAMES  # noqa: E402
from pacerplus.pipeline.registry import run_stage  # noqa: E402
from pacerplus.stages.keypoints.facing import project  # noqa: E402

LIDAR = {"views": "all", "lidar": 100.0, "root_xy": "fit", "root_z": "fit", "foot_prior": 0.1}
MODES: dict[str, dict] = {
    "best": {},
    "all": {"pose3d": {"views": "all"}},
    "all_lidar": {"pose3d": LIDAR},
    "all_lidar_scale": {"pose3d": {**LIDAR, "body_scale": True, "lidar_confidence": 0.6}},
    "all_lidar_scale_box": {"pose3d": {**LIDAR, "body_scale": True, "lidar_confidence": 0.6, "box": 1.0}},
    "lifter": {"pose3d": {"target": "lifter"}},
    "all_lidar_scale_lifter": {"pose3d": {**LIDAR, "body_scale": True, "lidar_confidence": 0.6, "target": "lifter"}},
}
SHARED = {"keypoints": {"cameras": "all"}}


def generate(out: Path, seed: int = 0) -> None:
    from pacerplus.synth.generate import generate_segment
    from pacerplus.synth.presets import preset_scenarios, segment_name

    for sc in preset_scenarios("benchmark", seed):
        seg = segment_name("benchmark", sc, seed)
        if not (out / "ground_truth" / seg / "scene.json").exists():
            tic = time.perf_counter()
            generate_segment(sc, seg, out, seed)
            print(f"generated {seg} in {time.perf_counter() - tic:.1f} s", flush=True)


def run_shared(log: Path, run: Path, seg: str, config: dict, reuse: bool) -> list[str]:
    """ingest, terrain and keypoints (cameras=all) of one segment into RUN/shared; its pedestrians."""
    shared = run / "shared"
    for stage, done in (("ingest", "segment.json"), ("terrain", "heightgrid.npz")):
        if not (reuse and (shared / seg / stage / done).exists()):
            run_stage(StageContext(stage, config, log, shared, seg))
    peds = read_json(shared / seg / "ingest" / "segment.json")["pedestrians"]
    for p in peds:
        if not (reuse and (shared / seg / "keypoints" / p / "keypoints.npz").exists()):
            run_stage(StageContext("keypoints", config, log, shared, seg, pedestrian=p))
    return peds


def run_pose3d(log: Path, run: Path, mode: str, seg: str, ped: str, config: dict, reuse: bool) -> float:
    """pose3d of one pedestrian in RUN/<mode> (shared stages linked in); its CPU seconds (0 if reused)."""
    out = run / mode / seg
    out.mkdir(parents=True, exist_ok=True)
    for stage in ("ingest", "terrain", "keypoints"):
        link = out / stage
        if not link.exists():
            link.symlink_to((run / "shared" / seg / stage).resolve(), target_is_directory=True)
    if reuse and (out / "pose3d" / ped / "reference.npz").exists():
        return 0.0
    tic = time.process_time()
    run_stage(StageContext("pose3d", config, log, run / mode, seg, pedestrian=ped))
    return time.process_time() - tic


def auc(pos: np.ndarray, neg: np.ndarray) -> float:
    """ROC AUC of scores: P(score of a positive > score of a negative), ties count half."""
    from scipy.stats import mannwhitneyu

    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    return float(mannwhitneyu(pos, neg).statistic / (len(pos) * len(neg)))


def interp_joints(clip_t: np.ndarray, joints: np.ndarray, t: np.ndarray) -> np.ndarray:
    flat = joints.reshape(len(clip_t), -1)
    return np.stack([np.interp(t, clip_t, flat[:, k]) for k in range(flat.shape[1])], 1).reshape(len(t), *joints.shape[1:])


def procrustes_errors(pred: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """[T, J] joint errors after aligning each frame's joints [T, J, 3] to the truth by the best
    rotation, scale and translation (PA-MPJPE)."""
    out = np.empty(pred.shape[:2])
    for k in range(len(pred)):
        p = pred[k] - pred[k].mean(0)
        g = truth[k] - truth[k].mean(0)
        u, s, vt = np.linalg.svd(p.T @ g)
        d = np.sign(np.linalg.det(u @ vt))
        s[-1] *= d
        u[:, -1] *= d
        rot = u @ vt
        scale = s.sum() / max((p ** 2).sum(), 1e-12)
        out[k] = np.linalg.norm(scale * p @ rot - g, axis=-1)
    return out


@dataclass(frozen=True)
class Truth:
    """A pedestrian's true world joints (its own body's where it has one), run frame, and its visibility."""

    t: np.ndarray  # [T] s
    joints: np.ndarray  # [T, 24, 3], origin-shifted like the run
    visible: np.ndarray  # [N, cameras, 24] bool, per log frame
    camera: dict[str, int]  # camera name -> column of `visible`
    row: dict[int, int]  # timestamp (us) -> row of `visible`


def read_truth(log: Path, shared: Path, seg: str, ped: str) -> Truth:
    shift = np.asarray(read_json(shared / seg / "ingest" / "segment.json")["origin_shift"], float)
    clip, joints = read_ground_truth_joints(ground_truth_clip_path(log, seg, ped))
    vis, vmeta = read_npz(log / "ground_truth" / seg / "visibility" / f"{ped}.npz")
    return Truth(clip.times, joints - shift, vis["visible"], {str(n): i for i, n in enumerate(vmeta["camera_names"])},
                 {int(ts): i for i, ts in enumerate(vis["timestamp_micros"])})


def keypoint_metrics(log: Path, shared: Path, seg: str, ped: str) -> dict[str, np.ndarray]:
    """2D error, box height, visibility and confidence of the best-view keypoints, per joint-frame."""
    ingest = shared / seg / "ingest"
    cams = {int(c["camera_name"]): c for c in read_json(ingest / "cameras.json")["cameras"]}
    ego = read_parquet(ingest / "ego_poses.parquet", ["frame_index", "world_from_vehicle"])
    wfv = {int(f): np.asarray(m, float).reshape(4, 4) for f, m in
           zip(ego.column("frame_index").to_pylist(), ego.column("world_from_vehicle").to_pylist())}
    truth = read_truth(log, shared, seg, ped)
    kp, _ = read_npz(shared / seg / "keypoints" / ped / "keypoints.npz")
    err, height, visible, conf = [], [], [], []
    for f in range(len(kp["timestamp_micros"])):
        cam, ts = int(kp["camera"][f]), int(kp["timestamp_micros"][f])
        if cam < 0 or ts not in truth.row:
            continue
        j = interp_joints(truth.t, truth.joints, np.array([ts / 1e6]))[0]
        uv = project(j, wfv[int(kp["frame_index"][f])], np.asarray(cams[cam]["vehicle_from_camera"], float),
                     np.asarray(cams[cam]["intrinsic_vector"], float))
        err.append(np.linalg.norm(kp["uv"][f] - uv, axis=-1))
        box = kp["box"][f]
        height.append(np.full(24, box[3] - box[1]))
        visible.append(truth.visible[truth.row[ts], truth.camera[CAMERA_NAMES[cam]]])
        conf.append(kp["conf"][f])
    return {k: np.array(v).reshape(-1) for k, v in (("err", err), ("height", height), ("visible", visible), ("conf", conf))}


def reference_metrics(log: Path, run: Path, mode: str, seg: str, ped: str) -> dict[str, np.ndarray]:
    """MPJPE, G-MPJPE and PA-MPJPE (m) of a mode's reference on the joint-frames visible in the
    chosen camera of the nearest log frame (the same joints in every mode), and G-MPJPE on all."""
    shared = run / "shared"
    truth = read_truth(log, shared, seg, ped)
    gt_t = truth.t
    kp, _ = read_npz(shared / seg / "keypoints" / ped / "keypoints.npz")
    ref, _ = read_npz(run / mode / seg / "pose3d" / ped / "reference.npz")
    t = ref["t"]
    pred = ref["joint_pos"].astype(np.float64)
    g = interp_joints(gt_t, truth.joints, t)
    near = np.abs(t[:, None] - kp["timestamp_micros"][None] / 1e6).argmin(1)
    vis30 = np.zeros((len(t), 24), bool)
    for k, f in enumerate(near):
        cam, ts = int(kp["camera"][f]), int(kp["timestamp_micros"][f])
        if cam >= 0 and ts in truth.row:
            vis30[k] = truth.visible[truth.row[ts], truth.camera[CAMERA_NAMES[cam]]]
    inside = (t >= gt_t[0]) & (t <= gt_t[-1])
    vis30 &= inside[:, None]
    rel = np.linalg.norm((pred - pred[:, :1]) - (g - g[:, :1]), axis=-1)
    world = np.linalg.norm(pred - g, axis=-1)
    pa = procrustes_errors(pred, g)
    return {"mpjpe": rel[vis30], "gmpjpe": world[vis30], "pampjpe": pa[vis30], "gmpjpe_all": world[inside].reshape(-1)}


def mm(v: np.ndarray) -> str:
    return f"{1000 * float(np.mean(v)):7.1f}" if len(v) else f"{'-':>7s}"


def table(title: str, key: str, rows: dict[str, dict[str, dict[str, np.ndarray]]], modes: list[str]) -> str:
    """One metric per scenario (rows) and mode (columns), joint-frames pooled per scenario, then overall."""
    lines = [f"\n{title}", f"{'scenario':28s} " + " ".join(f"{m:>16s}" for m in modes)]
    pooled: dict[str, list[np.ndarray]] = {m: [] for m in modes}
    for name, per_mode in rows.items():
        lines.append(f"{name:28s} " + " ".join(f"{mm(per_mode[m][key]):>16s}" for m in modes))
        for m in modes:
            pooled[m].append(per_mode[m][key])
    lines.append(f"{'ALL (joint-frames pooled)':28s} " + " ".join(f"{mm(np.concatenate(pooled[m])):>16s}" for m in modes))
    return "\n".join(lines)


def keypoint_summary(m: dict[str, np.ndarray]) -> str:
    v = m["visible"].astype(bool)
    pck = float((m["err"][v] < 0.1 * m["height"][v]).mean()) if v.any() else float("nan")
    cv = float(m["conf"][v].mean()) if v.any() else float("nan")
    co = float(m["conf"][~v].mean()) if (~v).any() else float("nan")
    return (f"best-view keypoints: PCK@0.1 {pck:.3f} on {int(v.sum())} visible joint-frames; confidence visible "
            f"{cv:.3f} / occluded {co:.3f} ({int((~v).sum())}), AUC {auc(m['conf'][v], m['conf'][~v]):.3f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--log", type=Path, help="a synthetic log folder (with ground_truth/)")
    ap.add_argument("--generate", type=Path, help="write the benchmark preset (seed 0) here first, then use it")
    ap.add_argument("--run", type=Path, default=None, help="run folder (default: LOG/../<LOG name>_perception_run)")
    ap.add_argument("--segments", type=int, default=0, help="only the first N segments (0 = all)")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=list(MODES), help="pose3d modes to compare")
    ap.add_argument("--reuse", action="store_true", help="keep stage outputs already in the run folder")
    ap.add_argument("--config", type=Path, default=None, help="user config under every mode's overrides")
    args = ap.parse_args()
    log = args.generate or args.log
    if log is None:
        ap.error("give --log or --generate")
    if args.generate:
        generate(args.generate)
    base = load_config(args.config, overrides={**SHARED, "keypoints": {**SHARED["keypoints"], "threads": 1},
                                               "pose3d": {"threads": 1}})
    run = args.run or log.parent / f"{log.name}_perception_run"
    segments = list_segments(log)[: args.segments or None]
    rows: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    cpu = {m: 0.0 for m in args.modes}
    seconds = 0.0
    kp_pooled: dict[str, list[np.ndarray]] = {}
    tic = time.perf_counter()
    for seg in segments:
        for ped in run_shared(log, run, seg, base, args.reuse):
            name = f"{seg.replace('synth_benchmark_', '').replace('_seed0', '')[:20]}/{ped}"
            kp, _ = read_npz(run / "shared" / seg / "keypoints" / ped / "keypoints.npz")
            seconds += len(kp["timestamp_micros"]) / 10.0
            rows[name] = {}
            for m in args.modes:
                cpu[m] += run_pose3d(log, run, m, seg, ped, deep_merge(base, MODES[m]), args.reuse)
                rows[name][m] = reference_metrics(log, run, m, seg, ped)
            for k, v in keypoint_metrics(log, run / "shared", seg, ped).items():
                kp_pooled.setdefault(k, []).append(v)
            print(f"{name}: " + ", ".join(f"{m} G-MPJPE {mm(rows[name][m]['gmpjpe']).strip()}" for m in args.modes), flush=True)
    print(table("MPJPE (mm), visible joints, root-relative", "mpjpe", rows, args.modes))
    print(table("G-MPJPE (mm), visible joints, world", "gmpjpe", rows, args.modes))
    print(table("PA-MPJPE (mm), visible joints, per-frame Procrustes", "pampjpe", rows, args.modes))
    print(table("G-MPJPE (mm), all joints, world", "gmpjpe_all", rows, args.modes))
    print("\npose3d CPU s per pedestrian-second: " + ", ".join(
        f"{m} {cpu[m] / max(seconds, 1e-9):.2f}" for m in args.modes) + f" ({seconds:.1f} pedestrian-seconds)")
    print(keypoint_summary({k: np.concatenate(v) for k, v in kp_pooled.items()}))
    print(f"wall time {time.perf_counter() - tic:.0f} s for {len(segments)} segments")
    return 0


if __name__ == "__main__":
    sys.exit(main())
