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
from pacerplus.core.catalogue import (CAMERAS, EGO_POSES, HEIGHTGRID, KEYPOINTS, PEDESTRIAN_POINTS, REFERENCE, TRACKS,
                                      PedestrianPointSet, read_pedestrian_points)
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
from pacerplus.stages.pose3d.confidence import lidar_supported
from pacerplus.stages.pose3d.ik import BoxEvidence, IKConfig, LidarEvidence, Reprojection, fit_pose
from pacerplus.stages.pose3d.surface import body_scale_from_boxes, scaled_skeleton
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


def keypoint_views(kp: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The keypoints' views: its view_* arrays (keypoints.cameras=all), else one per seen frame
    from the per-frame (best camera) arrays. Keys row, camera, uv, conf, box (and joints3d)."""
    if "view_row" in kp:
        out = {k: kp[f"view_{k}"] for k in ("row", "camera", "uv", "conf", "box")}
        if "view_joints3d" in kp:
            out["joints3d"] = kp["view_joints3d"]
        return out
    seen = np.flatnonzero(np.asarray(kp["camera"]) >= 0)
    out = {"row": seen, **{k: kp[k][seen] for k in ("camera", "uv", "conf", "box")}}
    if "joints3d" in kp:
        out["joints3d"] = kp["joints3d"][seen]
    return out


def view_targets(views: dict[str, np.ndarray], frame_index: np.ndarray, cameras: dict[int, dict[str, Any]],
                 world_from_vehicle: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """[F, 24, 3] pelvis-relative world joint vectors and [F, 24] confidences from every view: per
    joint the confidence-weighted mean of the views' 3D guesses turned into the world, and the
    highest confidence of any view (a joint one camera sees is seen)."""
    F = len(frame_index)
    num = np.zeros((F, SKELETON.num_joints, 3))
    den = np.zeros((F, SKELETON.num_joints))
    conf = np.zeros((F, SKELETON.num_joints))
    j3d = views["joints3d"].astype(np.float64)
    for v, (row, cam) in enumerate(zip(views["row"], views["camera"])):
        fi = int(frame_index[row])
        if not np.isfinite(j3d[v]).all() or fi not in world_from_vehicle or int(cam) not in cameras:
            continue
        c = cameras[int(cam)]
        box = views["box"][v]
        rot = world_from_model(np.array([(box[0] + box[2]) / 2, (box[1] + box[3]) / 2]),
                               np.asarray(c["intrinsic_vector"], float), np.asarray(c["vehicle_from_camera"], float),
                               world_from_vehicle[fi])
        w = views["conf"][v].astype(np.float64) + 1e-6
        num[row] += w[:, None] * ((j3d[v] - j3d[v, :1]) @ rot.T)
        den[row] += w
        conf[row] = np.maximum(conf[row], views["conf"][v])
    out = np.where(den[..., None] > 0, num / np.maximum(den, 1e-12)[..., None], np.nan)
    return out, conf


def view_reprojection(views: dict[str, np.ndarray], frame_index: np.ndarray, cameras: dict[int, dict[str, Any]],
                      world_from_vehicle: dict[int, np.ndarray], anchor: np.ndarray) -> Reprojection:
    """The 2D joints of every view with its camera, for the IK's reprojection term."""
    V = len(views["row"])
    cfw = np.full((V, 4, 4), np.nan)
    intr = np.full((V, 4), np.nan)
    for v, (row, cam) in enumerate(zip(views["row"], views["camera"])):
        fi = int(frame_index[row])
        if fi not in world_from_vehicle or int(cam) not in cameras:
            continue
        c = cameras[int(cam)]
        cfw[v] = np.linalg.inv(world_from_vehicle[fi] @ np.asarray(c["vehicle_from_camera"], float))
        intr[v] = np.asarray(c["intrinsic_vector"], float)[:4]
    ok = np.isfinite(intr).all(-1)
    box = views["box"].astype(np.float64)
    return Reprojection(
        anchor=anchor, camera_from_world=cfw, intrinsic=intr, uv=views["uv"].astype(np.float64),
        weights=np.where(ok[:, None], views["conf"], 0.0).astype(np.float64),
        height_px=np.where(ok, box[:, 3] - box[:, 1], np.nan), row=np.asarray(views["row"], int),
    )


def lidar_evidence(points: PedestrianPointSet | None, frame_index: np.ndarray, anchor: np.ndarray,
                   max_points: int) -> LidarEvidence | None:
    """The returns on the pedestrian at its keypoint frames, at most `max_points` per frame (evenly
    spaced in the artefact's order); None without any."""
    if points is None or len(points.xyz) == 0:
        return None
    slot = {int(fi): k for k, fi in enumerate(frame_index)}
    rows, xyz = [], []
    for fi in np.unique(points.frame_index):
        if int(fi) not in slot:
            continue
        sel = np.flatnonzero(points.frame_index == fi)
        if len(sel) > max_points:
            sel = sel[np.round(np.linspace(0, len(sel) - 1, max_points)).astype(int)]
        rows.append(np.full(len(sel), slot[int(fi)]))
        xyz.append(points.xyz[sel])
    if not rows:
        return None
    return LidarEvidence(anchor=anchor, row=np.concatenate(rows), xyz=np.concatenate(xyz))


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
    body_scale: float = 1.0  # the skeleton's scale (pose3d.body_scale)
    joint_pos: np.ndarray | None = None  # [T, 24, 3] FK of the scaled skeleton (body_scale != 1), else None
    frames_with_lidar: int = 0  # log frames with LiDAR returns used by the fit
    joints_lidar_supported: int = 0  # joint-frames (10 Hz) whose confidence the LiDAR rule raised


def fit_reference(kp: dict[str, np.ndarray], track: dict[str, np.ndarray], rows: list[int], targets: np.ndarray,
                  init: np.ndarray | None, reproj: Reprojection, grid: HeightGrid | None, cfg: Pose3DSettings,
                  seed: int, lidar: LidarEvidence | None = None, conf: np.ndarray | None = None) -> Fitted:
    """IK of the skeleton's rotations to the world joint `targets` [F, 24, 3] (10 Hz; with the 2D
    views of `reproj` and the LiDAR returns of `lidar`), resampled to 30 Hz, the root on the box
    track (`track` rows `rows` per keypoint frame), feet on the ground. `conf` [F, 24]: the joints'
    confidences (default the keypoints' `conf`)."""
    conf = (kp["conf"] if conf is None else conf).astype(np.float64)
    weights = np.where(np.isfinite(targets).all(-1), conf, 0.0)
    ik_cfg = IKConfig(smoothing=cfg.smoothing, iterations=cfg.iterations, min_weight=cfg.min_confidence,
                      reprojection=cfg.reprojection, lidar=cfg.lidar, lidar_scale=cfg.lidar_scale,
                      foot_prior=cfg.foot_prior, box=cfg.box)
    trk = {k: np.asarray(track[k], float)[rows]
           for k in ("center_x", "center_y", "center_z", "length", "width", "height", "heading")}
    scale = body_scale_from_boxes(trk["height"]) if cfg.body_scale else 1.0
    skeleton = scaled_skeleton(scale)
    use_lidar = lidar is not None and cfg.lidar > 0
    fitted = fit_pose(targets, weights, ik_cfg, seed=seed, init_quat=init, reproj=reproj,
                      lidar=lidar if use_lidar else None, skeleton=skeleton,
                      root_yaw=trk["heading"] if use_lidar else None,
                      box=BoxEvidence(np.stack([trk["center_x"], trk["center_y"], trk["center_z"]], -1),
                                      np.stack([trk["length"], trk["width"], trk["height"]], -1), trk["heading"]))
    local = fitted.local_quat
    supported = 0
    if cfg.lidar_confidence > 0 and lidar is not None:
        sup = lidar_supported(fitted, lidar, skeleton, cfg.lidar_confidence_points, cfg.lidar_confidence_distance)
        raise_to = sup & (conf < cfg.lidar_confidence)
        supported = int(raise_to.sum())
        conf = np.where(raise_to, cfg.lidar_confidence, conf)

    # 10 Hz -> 30 Hz on the pedestrian's own time base.
    times = kp["timestamp_micros"].astype(np.float64) / 1e6
    t30 = uniform_times(times[0], times[-1], FPS)
    local30 = resample_rotations(times, local, t30) if len(times) > 1 else np.repeat(local, len(t30), 0)
    conf30 = np.clip(resample_series(times, conf, t30), 0.0, 1.0)
    xy30 = resample_series(times, np.stack([trk["center_x"], trk["center_y"]], -1), t30)
    if cfg.root_xy == "fit":
        xy30 = xy30 + resample_series(times, fitted.offset[:, :2], t30)
    bottom30 = np.interp(t30, times, trk["center_z"] - trk["height"] / 2)
    if cfg.heading == "box":
        local30[:, 0] = with_heading(local30[:, 0], resample_heading(times, trk["heading"], t30))

    ground = GroundModel(grid, bottom30)
    root30 = feet_on_ground(xy30, local30, ground)
    fit_z = None
    if cfg.root_z == "fit":  # the fitted pelvis height (the LiDAR's, where it has returns)
        fit_z = resample_series(times, trk["center_z"] + fitted.offset[:, 2], t30)
        root30[:, 2] = fit_z
    clip = MotionClip(root30, local30, fps=FPS, t0=float(t30[0]))
    joint_pos = None
    if scale != 1.0:  # the pedestrian's own size, its feet on the same ground (simulate uses the clip's)
        root_s = feet_on_ground(xy30, local30, ground, skeleton)
        if fit_z is not None:
            root_s[:, 2] = fit_z
        joint_pos, _ = fk_numpy(root_s, local30, skeleton)
    frames_lidar = int(len(np.unique(lidar.row))) if use_lidar and lidar is not None else 0
    return Fitted(clip, conf30, t30, ground.source, int(np.isfinite(targets).all(-1).any(-1).sum()), scale, joint_pos,
                  frames_lidar, supported)


def run(ctx: StageContext) -> None:
    ped = ctx.pedestrian
    assert ped is not None
    cfg = ctx.settings(Pose3DSettings)
    threads = job_threads(ctx.config, "pose3d")
    import torch

    torch.set_num_threads(max(1, threads))
    kp_path = ctx.path(KEYPOINTS)
    kp, kp_meta = read_npz(kp_path)
    if "joints3d" not in kp and not cfg.hmr.enabled and cfg.target == "blazepose":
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
    conf = kp["conf"].astype(np.float64)
    if cfg.views == "all" and "view_row" not in kp:
        log.warning("%s: no view_* arrays (keypoints.cameras is not 'all'): pose3d.views=all uses the best views", kp_path)
    views = keypoint_views(kp) if cfg.views == "all" and "view_row" in kp else None
    if cfg.hmr.enabled:
        targets, init = hmr_targets(ctx, HMRModel(cfg.hmr, threads), kp, cameras, wfv)
    elif cfg.target == "lifter":  # the best view's 2D keypoints lifted; every view still reprojects (views=all)
        from pacerplus.lifter.runtime import Lifter
        from pacerplus.lifter.targets import lifter_targets

        targets, _ = lifter_targets(kp, cameras, wfv, Lifter(cfg.lifter_path(), threads))
    elif views is not None:
        targets, conf = view_targets(views, kp["frame_index"], cameras, wfv)
    else:
        targets = world_targets(kp, cameras, wfv)
    weights = np.where(np.isfinite(targets).all(-1), conf, 0.0)
    if not ((weights >= cfg.min_confidence) & (weights > 0)).any():
        raise InputError(f"{kp_path}: pedestrian {ped}: no joint with confidence >= pose3d.min_confidence="
                         f"{cfg.min_confidence:g} in {len(seen)} frames; no reference can be fitted")
    anchor = np.stack([np.asarray(track[k], float)[rows] for k in ("center_x", "center_y", "center_z")], -1)
    if views is not None:
        seen_rows = np.zeros(len(anchor), bool)
        seen_rows[views["row"]] = True
        reproj = view_reprojection(views, kp["frame_index"], cameras, wfv, np.where(seen_rows[:, None], anchor, np.nan))
    else:
        reproj = reprojection_evidence(kp, cameras, wfv, anchor)
    lidar = None
    if cfg.lidar > 0 or cfg.lidar_confidence > 0:
        points = read_pedestrian_points(ctx.segment_dir, ped)
        if points is None:
            log.warning("%s not found: pose3d.lidar and pose3d.lidar_confidence have no returns to use",
                        ctx.path(PEDESTRIAN_POINTS))
        lidar = lidar_evidence(points, kp["frame_index"], anchor, cfg.lidar_max_points)
    grid_path = ctx.path(HEIGHTGRID)
    grid = HeightGrid.load(grid_path) if grid_path.exists() else None
    fitted = fit_reference(kp, track, rows, targets, init, reproj, grid, cfg, ctx.seed,  # type: ignore[arg-type]
                           lidar=lidar, conf=conf)

    clip = fitted.clip
    meta = clip.to_meta({
        **provenance(ctx.config, ctx.seed),
        "source": f"pose3d from the HMR model {cfg.hmr.path}" if cfg.hmr.enabled
        else f"pose3d from the lifter {cfg.lifter} on {kp_meta.get('model', {}).get('kind', '?')} keypoints"
        if cfg.target == "lifter" else f"pose3d from {kp_meta.get('model', {}).get('kind', '?')} keypoints",
        "segment": ctx.segment,
        "pedestrian": ped,
        "ground": fitted.ground,
        "heading": cfg.heading,
        "frames_with_pose": fitted.frames_with_pose,
        "log_frames": int(len(kp["timestamp_micros"])),
        **({} if cfg.views == "best" and cfg.lidar == 0 and not cfg.body_scale and cfg.lidar_confidence == 0 else {
            "views": "all" if views is not None else "best",
            "frames_with_lidar": fitted.frames_with_lidar,
            "body_scale": fitted.body_scale,
            "root_xy": cfg.root_xy,
            "joints_lidar_supported": fitted.joints_lidar_supported,
        }),
    })
    out = ctx.path(REFERENCE)
    validate(meta, str(REFERENCE.schema), str(out))
    validate(meta, META_SCHEMA, str(out))
    write_npz(
        out,
        meta=meta,
        root_pos=clip.root_pos,
        local_quat=clip.local_quat,
        joint_pos=(clip.joint_positions() if fitted.joint_pos is None else fitted.joint_pos).astype(np.float32),
        conf=fitted.conf.astype(np.float32),
        t=fitted.t,
    )
    log.info("pose3d %s/%s: %d frames at 30 Hz, ground from %s", ctx.segment, ped, len(fitted.t), fitted.ground)
