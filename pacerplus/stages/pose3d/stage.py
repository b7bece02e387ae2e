"""The pose3d stage: per pedestrian, a kinematic reference motion at 30 Hz in the world frame.

Inputs: KEYPOINTS (joints3d in the model's frame, conf, camera, box), ingest's TRACKS,
EGO_POSES and CAMERAS, and terrain's HEIGHTGRID if present.
Steps: model-frame 3D joints -> world-oriented vectors per frame (camera.py), IK of the fixed
skeleton's rotations with robust temporal smoothing (ik.py), resampling 10 -> 30 Hz (slerp),
root at the box track's centre with the box heading, feet on the ground (placement.py).
Output: REFERENCE: a MotionClip (root_pos, local_quat, joint_pos; meta fps 30, t0) plus
`conf [T,24]` and `t [T]` at 30 Hz. `run` = read -> `fit_reference` (pure) -> write.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import pyarrow.compute as pc

from pacerplus.core.resources import job_threads
from pacerplus.core.artefacts import provenance, read_json, read_npz, read_parquet, write_npz
from pacerplus.core.catalogue import CAMERAS, EGO_POSES, HEIGHTGRID, KEYPOINTS, REFERENCE, TRACKS
from pacerplus.core.config import validate
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import from_matrix, to_matrix
from pacerplus.body.skeleton import SKELETON, fk_numpy
from pacerplus.io.waymo.reader import SegmentReader
from pacerplus.io.waymo.schema import CAMERA
from pacerplus.core.stage import StageContext
from pacerplus.stages.pose3d.camera import world_from_model
from pacerplus.stages.pose3d.hmr import HMRModel
from pacerplus.stages.pose3d.ik import IKConfig, Reprojection, fit_rotations
from pacerplus.stages.pose3d.settings import Pose3DSettings
from pacerplus.stages.pose3d.placement import (
    GroundModel,
    feet_on_ground,
    resample_heading,
    resample_rotations,
    resample_series,
    uniform_times,
    with_heading,
)

log = logging.getLogger(__name__)
FPS = 30.0
META_SCHEMA = "artefacts/pose3d.schema.json"  # besides REFERENCE.schema (the MotionClip's)


def _rows(table, ped: str) -> dict[str, np.ndarray]:
    rows = table.filter(pc.equal(table.column("laser_object_id"), ped))
    return {n: rows.column(n).to_numpy(zero_copy_only=False) for n in rows.column_names}


def world_targets(kp: dict[str, np.ndarray], cameras: dict[int, dict[str, Any]], world_from_vehicle: dict[int, np.ndarray]) -> np.ndarray:
    """[F, 24, 3] pelvis-relative world-oriented joint vectors (NaN where the frame has none)."""
    j3d = kp["joints3d"].astype(np.float64)
    out = np.full(j3d.shape, np.nan)
    for f in range(len(j3d)):
        cam = int(kp["camera"][f])
        fi = int(kp["frame_index"][f])
        if cam < 0 or not np.isfinite(j3d[f]).all() or fi not in world_from_vehicle:
            continue
        c = cameras[cam]
        box = kp["box"][f]
        centre = np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2])
        rot = world_from_model(centre, np.asarray(c["intrinsic_vector"], float), np.asarray(c["vehicle_from_camera"], float),
                               world_from_vehicle[fi])
        rel = j3d[f] - j3d[f, :1]
        out[f] = rel @ rot.T
    return out


IMAGE_COLUMN = "[CameraImageComponent].image"


def hmr_targets(ctx: StageContext, model: HMRModel, kp: dict[str, np.ndarray], cameras: dict[int, dict[str, Any]],
                world_from_vehicle: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """[F, 24, 3] pelvis-relative world joint vectors from the HMR model's SMPL pose and [F, 24, 4]
    the pose itself with the root in the world (NaN where unseen)."""
    want = {(int(ts), int(c)): f for f, (ts, c) in enumerate(zip(kp["timestamp_micros"], kp["camera"])) if c >= 0}
    crops: dict[int, np.ndarray] = {}
    reader = SegmentReader(ctx.log_dir, ctx.segment)
    for ts, rows in reader.iter_frames("camera_image", columns=[CAMERA, IMAGE_COLUMN]):
        for r, cam in enumerate(rows.column(CAMERA).to_numpy()):
            f = want.get((ts, int(cam)))
            if f is None:
                continue
            data = np.frombuffer(rows.column(IMAGE_COLUMN)[r].as_py(), np.uint8)
            bgr = cv2.imdecode(data, cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError(f"{reader.path('camera_image')}: undecodable image at {ts}, camera {int(cam)}")
            crops[f] = model.crop(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), kp["box"][f])
    out = np.full((len(kp["camera"]), SKELETON.num_joints, 3), np.nan)
    quats = np.full((len(kp["camera"]), SKELETON.num_joints, 4), np.nan)
    frames = sorted(crops)
    if not frames:
        return out, quats
    local = model.infer(np.stack([crops[f] for f in frames]))
    for f, q in zip(frames, local):
        c = cameras[int(kp["camera"][f])]
        box = kp["box"][f]
        rot = world_from_model(np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2]),
                               np.asarray(c["intrinsic_vector"], float), np.asarray(c["vehicle_from_camera"], float),
                               world_from_vehicle[int(kp["frame_index"][f])])
        q = q.copy()
        q[0] = from_matrix(rot @ to_matrix(q[0]))
        pos, _ = fk_numpy(np.zeros((1, 3)), q[None])
        out[f] = pos[0] - pos[0, :1]
        quats[f] = q
    return out, quats


def reprojection_evidence(kp: dict[str, np.ndarray], cameras: dict[int, dict[str, Any]],
                          world_from_vehicle: dict[int, np.ndarray], anchor: np.ndarray) -> Reprojection:
    """The 2D joints of each seen frame with its camera, for the IK's reprojection term."""
    F = len(kp["camera"])
    cfw = np.full((F, 4, 4), np.nan)
    intr = np.full((F, 4), np.nan)
    for f in range(F):
        cam, fi = int(kp["camera"][f]), int(kp["frame_index"][f])
        if cam < 0 or fi not in world_from_vehicle:
            continue
        c = cameras[cam]
        cfw[f] = np.linalg.inv(world_from_vehicle[fi] @ np.asarray(c["vehicle_from_camera"], float))
        intr[f] = np.asarray(c["intrinsic_vector"], float)[:4]
    seen = np.isfinite(intr).all(-1)
    box = kp["box"].astype(np.float64)
    return Reprojection(
        anchor=np.where(seen[:, None], anchor, np.nan), camera_from_world=cfw, intrinsic=intr,
        uv=kp["uv"].astype(np.float64), weights=np.where(seen[:, None], kp["conf"], 0.0).astype(np.float64),
        height_px=np.where(seen, box[:, 3] - box[:, 1], np.nan),
    )


@dataclass(frozen=True)
class Fitted:
    """What `fit_reference` gives: the 30 Hz clip, its confidences and times, where the ground came from."""

    clip: MotionClip
    conf: np.ndarray  # [T, 24] float
    t: np.ndarray  # [T] s
    ground: str  # GroundModel.source
    frames_with_pose: int


def fit_reference(kp: dict[str, np.ndarray], track: dict[str, np.ndarray], rows: list[int], targets: np.ndarray,
                  init: np.ndarray | None, reproj: Reprojection, grid: HeightGrid | None, cfg: Pose3DSettings,
                  seed: int) -> Fitted:
    """IK of the skeleton's rotations to the world joint `targets` [F, 24, 3] (10 Hz), resampled to
    30 Hz, the root on the box track (`track` rows `rows` per keypoint frame), feet on the ground."""
    conf = kp["conf"].astype(np.float64)
    weights = np.where(np.isfinite(targets).all(-1), conf, 0.0)
    ik_cfg = IKConfig(smoothing=cfg.smoothing, iterations=cfg.iterations, min_weight=cfg.min_confidence,
                      reprojection=cfg.reprojection)
    local = fit_rotations(targets, weights, ik_cfg, seed=seed, init_quat=init, reproj=reproj)

    # 10 Hz -> 30 Hz on the pedestrian's own time base.
    times = kp["timestamp_micros"].astype(np.float64) / 1e6
    t30 = uniform_times(times[0], times[-1], FPS)
    local30 = resample_rotations(times, local, t30) if len(times) > 1 else np.repeat(local, len(t30), 0)
    conf30 = np.clip(resample_series(times, conf, t30), 0.0, 1.0)
    trk = {k: np.asarray(track[k], float)[rows] for k in ("center_x", "center_y", "center_z", "height", "heading")}
    xy30 = resample_series(times, np.stack([trk["center_x"], trk["center_y"]], -1), t30)
    bottom30 = np.interp(t30, times, trk["center_z"] - trk["height"] / 2)
    if cfg.heading == "box":
        local30[:, 0] = with_heading(local30[:, 0], resample_heading(times, trk["heading"], t30))

    ground = GroundModel(grid, bottom30)
    root30 = feet_on_ground(xy30, local30, ground)
    clip = MotionClip(root30, local30, fps=FPS, t0=float(t30[0]))
    return Fitted(clip, conf30, t30, ground.source, int(np.isfinite(targets).all(-1).any(-1).sum()))


def run(ctx: StageContext) -> None:
    ped = ctx.pedestrian
    assert ped is not None
    cfg = ctx.settings(Pose3DSettings)
    threads = job_threads(ctx.config, "pose3d")
    import torch

    torch.set_num_threads(max(1, threads))
    kp_path = ctx.path(KEYPOINTS)
    kp, kp_meta = read_npz(kp_path)
    if "joints3d" not in kp and not cfg.hmr.enabled:
        raise InputError(f"{kp_path}: no 'joints3d' array (the keypoint model gives no 3D landmarks; "
                         "use a 3D model such as blazepose)")
    cameras = {int(c["camera_name"]): c for c in read_json(ctx.path(CAMERAS))["cameras"]}
    ego = read_parquet(ctx.path(EGO_POSES), ["frame_index", "world_from_vehicle"])
    wfv = {int(fi): np.asarray(m, float).reshape(4, 4) for fi, m in
           zip(ego.column("frame_index").to_pylist(), ego.column("world_from_vehicle").to_pylist())}
    track = _rows(read_parquet(ctx.path(TRACKS)), ped)
    if len(track.get("frame_index", [])) == 0:
        raise InputError(f"{ctx.path(TRACKS)}: no rows for laser_object_id '{ped}'")
    order = np.argsort(track["frame_index"], kind="stable")
    track = {k: v[order] for k, v in track.items()}
    by_frame = {int(fi): k for k, fi in enumerate(track["frame_index"])}
    rows = [by_frame.get(int(fi)) for fi in kp["frame_index"]]
    if any(r is None for r in rows):
        raise InputError(f"{kp_path}: frames not in {ctx.path(TRACKS)} for '{ped}'")

    seen = np.asarray(kp["camera"]) >= 0
    if not seen.any():
        raise InputError(f"{kp_path}: pedestrian {ped}: seen in no camera in {len(seen)} frames (camera all -1); "
                         "no reference can be fitted")
    init = None
    if cfg.hmr.enabled:
        targets, init = hmr_targets(ctx, HMRModel(cfg.hmr, threads), kp, cameras, wfv)
    else:
        targets = world_targets(kp, cameras, wfv)
    weights = np.where(np.isfinite(targets).all(-1), kp["conf"].astype(np.float64), 0.0)
    if not ((weights >= cfg.min_confidence) & (weights > 0)).any():
        raise InputError(f"{kp_path}: pedestrian {ped}: no joint with confidence >= pose3d.min_confidence="
                         f"{cfg.min_confidence:g} in {len(seen)} frames; no reference can be fitted")
    anchor = np.stack([np.asarray(track[k], float)[rows] for k in ("center_x", "center_y", "center_z")], -1)
    reproj = reprojection_evidence(kp, cameras, wfv, anchor)
    grid_path = ctx.path(HEIGHTGRID)
    grid = HeightGrid.load(grid_path) if grid_path.exists() else None
    fitted = fit_reference(kp, track, rows, targets, init, reproj, grid, cfg, ctx.seed)  # type: ignore[arg-type]

    clip = fitted.clip
    meta = clip.to_meta({
        **provenance(ctx.config, ctx.seed),
        "source": f"pose3d from the HMR model {cfg.hmr.path}" if cfg.hmr.enabled
        else f"pose3d from {kp_meta.get('model', {}).get('kind', '?')} keypoints",
        "segment": ctx.segment,
        "pedestrian": ped,
        "ground": fitted.ground,
        "heading": cfg.heading,
        "frames_with_pose": fitted.frames_with_pose,
        "log_frames": int(len(kp["timestamp_micros"])),
    })
    out = ctx.path(REFERENCE)
    validate(meta, str(REFERENCE.schema), str(out))
    validate(meta, META_SCHEMA, str(out))
    write_npz(
        out,
        meta=meta,
        root_pos=clip.root_pos,
        local_quat=clip.local_quat,
        joint_pos=clip.joint_positions().astype(np.float32),
        conf=fitted.conf.astype(np.float32),
        t=fitted.t,
    )
    log.info("pose3d %s/%s: %d frames at 30 Hz, ground from %s", ctx.segment, ped, len(fitted.t), fitted.ground)
