"""Measure pose3d's IK targets on real pipeline keypoints against a synthetic log's ground truth.

    python -m pacerplus.lifter.compare --run RUN --log LOG [--model FILE] [--out FILE.json]

For every segment under RUN with keypoints (RUN/<segment>/keypoints/<ped>/keypoints.npz and
RUN/<segment>/ingest/{cameras.json, ego_poses.parquet}) and ground truth
(LOG/ground_truth/<segment>/pedestrians/<ped>.npz), the world-oriented pelvis-relative joints of
(a) BlazePose's joints3d through pose3d's `world_targets`, (b) the lifter through `lifter_targets`
and (c) a trivial baseline, the lifter's training mean pose (in each frame's model frame) through
`lifter_targets`, are compared with the ground truth's at the keypoint frames' times: MPJPE over
the 23 joints below the pelvis (mm), on the frames both have, for all joints and split by the
keypoint confidence (>= 0.5 seen, < 0.5 doubtful or hidden). With `--ik`, also the FK of pose3d's
IK fit (`ik.fit_rotations`, its default settings, 3D term only: no reprojection) to (a) and to (b)
(weights: the keypoint confidences, as pose3d uses them; and (b') the lifter's targets with every
weight at least LIFTER_WEIGHT_FLOOR, the lifter's rotations as the fit's start).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import read_json, read_npz, read_parquet
from pacerplus.lifter.runtime import SHIPPED, Lifter
from pacerplus.lifter.targets import lifter_targets
from pacerplus.motion.clip import MotionClip

CONF_SPLIT = 0.5
LIFTER_WEIGHT_FLOOR = 0.5
METHODS = ("blazepose", "lifter", "mean_pose")


class MeanPose:
    """A stand-in lifter that always answers the lifter's training mean pose (identity rotations)."""

    def __init__(self, lifter: Lifter):
        if lifter.mean_pose is None:
            raise ValueError(f"{lifter.path}: no mean_pose in the metadata")
        self.window, self.pose = lifter.window, lifter.mean_pose

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.repeat(self.pose[None], len(x), 0), np.tile(np.eye(3), (len(x), len(self.pose), 1, 1))


def _ego(path: Path) -> dict[int, np.ndarray]:
    ego = read_parquet(path, ["frame_index", "world_from_vehicle"])
    return {int(fi): np.asarray(m, float).reshape(4, 4) for fi, m in
            zip(ego.column("frame_index").to_pylist(), ego.column("world_from_vehicle").to_pylist())}


def truth_vectors(clip: MotionClip, times: np.ndarray) -> np.ndarray:
    """[F, 24, 3] ground-truth pelvis-relative joints at `times` (s; nearest clip frame, NaN outside)."""
    joints = clip.joint_positions()
    k = np.round((times - clip.t0) * clip.fps).astype(int)
    ok = (k >= 0) & (k < len(joints))
    out = np.full((len(times), joints.shape[1], 3), np.nan)
    out[ok] = joints[k[ok]] - joints[k[ok], :1]
    return out


def errors_mm(pred: np.ndarray, truth: np.ndarray, conf: np.ndarray, frames: np.ndarray) -> dict[str, Any]:
    """MPJPE (mm) over the 23 joints below the pelvis on `frames`, all and split by confidence."""
    e = np.linalg.norm(pred[frames, 1:] - truth[frames, 1:], axis=-1) * 1000.0
    c = conf[frames, 1:]
    return {"mpjpe_mm": float(e.mean()) if e.size else None,
            "seen_mm": float(e[c >= CONF_SPLIT].mean()) if (c >= CONF_SPLIT).any() else None,
            "hidden_mm": float(e[c < CONF_SPLIT].mean()) if (c < CONF_SPLIT).any() else None,
            "hidden_share": float((c < CONF_SPLIT).mean()) if c.size else None,
            "median_frame_mm": float(np.median(e.mean(-1))) if e.size else None}


def ik_vectors(targets: np.ndarray, weights: np.ndarray, init: np.ndarray | None = None) -> np.ndarray:
    """[F, 24, 3] pelvis-relative FK of pose3d's IK fit to `targets` (3D term only)."""
    from pacerplus.body.skeleton import fk_numpy
    from pacerplus.stages.pose3d.ik import IKConfig, fit_rotations

    w = np.where(np.isfinite(targets).all(-1), weights, 0.0)
    local = fit_rotations(targets, w, IKConfig(), seed=0, init_quat=init)
    pos, _ = fk_numpy(np.zeros((len(local), 3)), local)
    return pos - pos[:, :1]


def pedestrian_row(seg_dir: Path, gt_path: Path, ped: str, lifter: Lifter, ik: bool = False) -> dict[str, Any]:
    from pacerplus.stages.pose3d.stage import world_targets

    kp, _ = read_npz(seg_dir / "keypoints" / ped / "keypoints.npz")
    cameras = {int(c["camera_name"]): c for c in read_json(seg_dir / "ingest" / "cameras.json")["cameras"]}
    wfv = _ego(seg_dir / "ingest" / "ego_poses.parquet")
    truth = truth_vectors(MotionClip.load(gt_path), kp["timestamp_micros"].astype(np.float64) / 1e6)
    blaze = world_targets(kp, cameras, wfv)
    lifted, quats = lifter_targets(kp, cameras, wfv, lifter)
    mean, _ = lifter_targets(kp, cameras, wfv, MeanPose(lifter))  # type: ignore[arg-type]
    frames = np.flatnonzero(np.isfinite(blaze).all((-1, -2)) & np.isfinite(lifted).all((-1, -2)) & np.isfinite(truth).all((-1, -2)))
    conf = kp["conf"].astype(np.float64)
    row = {"segment": seg_dir.name, "pedestrian": ped, "frames": int(len(kp["camera"])), "compared": int(len(frames)),
           **{k: errors_mm(v, truth, conf, frames) for k, v in zip(METHODS, (blaze, lifted, mean))}}
    if ik:
        row["ik_blazepose"] = errors_mm(ik_vectors(blaze, conf), truth, conf, frames)
        row["ik_lifter"] = errors_mm(ik_vectors(lifted, conf), truth, conf, frames)
        row["ik_lifter_floor"] = errors_mm(ik_vectors(lifted, np.maximum(conf, LIFTER_WEIGHT_FLOOR), quats), truth, conf, frames)
    return row


def compare(run: Path, log: Path, lifter: Lifter, ik: bool = False) -> list[dict[str, Any]]:
    rows = []
    for seg_dir in sorted(p for p in Path(run).iterdir() if (p / "keypoints").is_dir()):
        for kp_dir in sorted((seg_dir / "keypoints").iterdir()):
            gt = Path(log) / "ground_truth" / seg_dir.name / "pedestrians" / f"{kp_dir.name}.npz"
            if (kp_dir / "keypoints.npz").is_file() and gt.is_file():
                rows.append(pedestrian_row(seg_dir, gt, kp_dir.name, lifter, ik))
    return rows


def pooled(rows: list[dict[str, Any]], key: str, field: str = "mpjpe_mm") -> float:
    """Frame-weighted mean of a field over the rows."""
    w = np.array([r["compared"] for r in rows if r[key][field] is not None], float)
    v = np.array([r[key][field] for r in rows if r[key][field] is not None], float)
    return float((w * v).sum() / w.sum()) if w.sum() else float("nan")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m pacerplus.lifter.compare", description=__doc__.split("\n\n")[0])
    p.add_argument("--run", type=Path, required=True)
    p.add_argument("--log", type=Path, required=True)
    p.add_argument("--model", type=Path, default=SHIPPED)
    p.add_argument("--out", type=Path, default=None)
    p.add_argument("--ik", action="store_true", help="also fit pose3d's IK to each target and compare its FK")
    args = p.parse_args(argv)
    rows = compare(args.run, args.log, Lifter(args.model), args.ik)
    print("| segment | pedestrian | frames | BlazePose MPJPE (seen / hidden) mm | lifter MPJPE (seen / hidden) mm | "
          "mean pose MPJPE mm | hidden share |")
    print("|---|---|---|---|---|---|---|")

    def f(v: float | None) -> str:
        return "-" if v is None else f"{v:.0f}"

    for r in rows:
        b, m = r["blazepose"], r["lifter"]
        print(f"| {r['segment']} | {r['pedestrian']} | {r['compared']} | {f(b['mpjpe_mm'])} ({f(b['seen_mm'])} / {f(b['hidden_mm'])}) | "
              f"{f(m['mpjpe_mm'])} ({f(m['seen_mm'])} / {f(m['hidden_mm'])}) | {f(r['mean_pose']['mpjpe_mm'])} | "
              f"{f(100 * (b['hidden_share'] or 0))} % |")
    if rows:
        print(f"| all (frame-weighted) | {len(rows)} | {sum(r['compared'] for r in rows)} | {pooled(rows, 'blazepose'):.0f} "
              f"({pooled(rows, 'blazepose', 'seen_mm'):.0f} / {pooled(rows, 'blazepose', 'hidden_mm'):.0f}) | "
              f"{pooled(rows, 'lifter'):.0f} ({pooled(rows, 'lifter', 'seen_mm'):.0f} / {pooled(rows, 'lifter', 'hidden_mm'):.0f}) | "
              f"{pooled(rows, 'mean_pose'):.0f} | |")
    if args.ik and rows:
        print(f"IK fits (frame-weighted MPJPE mm, seen / hidden): BlazePose {pooled(rows, 'ik_blazepose'):.0f} "
              f"({pooled(rows, 'ik_blazepose', 'seen_mm'):.0f} / {pooled(rows, 'ik_blazepose', 'hidden_mm'):.0f}), lifter "
              f"{pooled(rows, 'ik_lifter'):.0f} ({pooled(rows, 'ik_lifter', 'seen_mm'):.0f} / {pooled(rows, 'ik_lifter', 'hidden_mm'):.0f}), "
              f"lifter with weights >= {LIFTER_WEIGHT_FLOOR} and its rotations as the start {pooled(rows, 'ik_lifter_floor'):.0f} "
              f"({pooled(rows, 'ik_lifter_floor', 'seen_mm'):.0f} / {pooled(rows, 'ik_lifter_floor', 'hidden_mm'):.0f})")
    if args.out:
        args.out.write_text(json.dumps({"rows": rows, "model": str(args.model)}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
