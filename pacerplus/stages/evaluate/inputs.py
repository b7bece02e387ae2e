"""Read what evaluate scores: per pedestrian the pose3d reference, its mask, the simulated
variants, plus the run's terrain and the log's ground truth (docs/INTERFACES.md, "Run directory"
and "Synthetic logs"). Every track carries its 30 Hz times; `frame_keys` turns them into
integers so tracks can be intersected exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow.compute as pc

from pacerplus.core.artefacts import read_npz, read_parquet
from pacerplus.core.catalogue import (
    HEIGHTGRID,
    HKP_LIDAR,
    KEYPOINTS,
    MASK,
    REFERENCE,
    SEGMENT,
    SIM,
    TRACK,
    ground_truth_clip_path,
    ground_truth_terrain_path,
    read_mask,
    read_reference,
    read_reference_conf,
    read_ground_truth_joints,
    read_segment,
)
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.names import is_path_component, name_of, path_component
from pacerplus.motion.clip import MotionClip
from pacerplus.body.humanoid import QPOS_SIZE, frame_from_qpos
from pacerplus.body.skeleton import SKELETON, fk_numpy

FPS = 30.0
SIM_VARIANTS = ("full", "masked")


def frame_keys(t: np.ndarray, origin: float, fps: float = FPS) -> np.ndarray:
    """Integer frame numbers of times on the shared 30 Hz time base, counted from `origin`
    (a time on that base, so every key is an exact integer before rounding)."""
    return np.round((np.asarray(t, dtype=float) - origin) * fps).astype(np.int64)


@dataclass(frozen=True)
class Track:
    """World joint positions on a time base, with optional per-joint validity and fall flags."""

    t: np.ndarray  # [T] s
    joints: np.ndarray  # [T, 24, 3] m
    valid: np.ndarray | None = None  # [T, 24] bool: joint-frames that hold a value
    fall: np.ndarray | None = None  # [T] bool: the controller declared a fall
    rot: np.ndarray | None = None  # [T, 24, 4] world joint orientations (wxyz), when known


@dataclass(frozen=True)
class PedestrianData:
    pedestrian: str
    reference: Track  # pose3d kinematic reference
    conf: np.ndarray | None  # [T, 24] pose3d confidences on the reference frames
    mask: np.ndarray | None  # [T, 24] bool on the reference frames (masks stage)
    sims: dict[str, Track] = field(default_factory=dict)  # variant -> simulated track
    ground_truth: Track | None = None
    lidar_hkp: Track | None = None  # the log's lidar keypoint labels, read when the reference may be them


def origin_shift(seg_dir: Path) -> np.ndarray:
    """[3] what ingest subtracted from the log's world frame (segment.json `origin_shift`; 0 without it).
    Run artefacts are in the shifted frame; the log's ground truth is not."""
    shift = read_segment(seg_dir).get("origin_shift") if SEGMENT.path(seg_dir).exists() else None
    return np.zeros(3) if shift is None else np.asarray(shift, dtype=float).reshape(3)


def clip_track(clip: MotionClip, shift: np.ndarray | None = None, joints: np.ndarray | None = None) -> Track:
    """A MotionClip as a 30 Hz track, moved by -`shift` (log frame -> run frame); `joints` [T, 24, 3]
    (a 30 Hz clip only) replace the skeleton's FK positions (a ground truth with a body of its own)."""
    if abs(clip.fps - FPS) > 1e-6:
        if joints is not None:
            raise InputError(f"a clip at {clip.fps:g} Hz with its own joint positions cannot be resampled to {FPS:g} Hz")
        clip = clip.resample(FPS)
    fk_joints, rot = clip.fk()
    joints = fk_joints if joints is None else joints
    if shift is not None:
        joints = joints - shift
    return Track(clip.times, joints, rot=rot)


def _on_reference_frames(path: Path, t: np.ndarray, values: np.ndarray, ref_t: np.ndarray, name: str) -> np.ndarray:
    """`values` (per frame) picked on the reference's frames; frames it lacks raise."""
    keys, ref_keys = frame_keys(t, ref_t[0]), frame_keys(ref_t, ref_t[0])
    idx = np.searchsorted(keys, ref_keys)
    idx = np.minimum(idx, len(keys) - 1)
    if len(keys) == 0 or np.any(keys[idx] != ref_keys):
        raise InputError(f"{path}: '{name}' does not cover the reference's frames {ref_t[0]:.3f}..{ref_t[-1]:.3f} s")
    return values[idx]


def mask_on_reference(seg_dir: Path, ped: str, ref_t: np.ndarray) -> np.ndarray:
    """masks' mask (pacerplus.core.catalogue.read_mask) on the reference's frames."""
    m = read_mask(seg_dir, ped)
    return _on_reference_frames(MASK.path(seg_dir, ped), m.t, m.mask, ref_t, "mask")


def read_sim(path: Path) -> Track:
    arrays, _ = read_npz(path)
    for key in ("joint_pos", "t"):
        if key not in arrays:
            raise InputError(f"{path}: missing array '{key}' ({SIM.stage}/<ped>/{SIM.name.format(variant='<variant>')})")
    joints = np.asarray(arrays["joint_pos"], dtype=float)
    if joints.shape != (len(arrays["t"]), SKELETON.num_joints, 3):
        raise InputError(f"{path}: 'joint_pos' has shape {joints.shape}, expected [T,24,3] matching 't'")
    fall = np.asarray(arrays["fall"], dtype=bool) if "fall" in arrays else None
    rot = None
    if "qpos" in arrays:
        qpos = np.asarray(arrays["qpos"], dtype=float)
        if qpos.shape != (len(arrays["t"]), QPOS_SIZE):
            raise InputError(f"{path}: 'qpos' has shape {qpos.shape}, expected [T,{QPOS_SIZE}] matching 't'")
        rot = fk_numpy(*frame_from_qpos(qpos))[1]
    return Track(np.asarray(arrays["t"], dtype=float), joints, fall=fall, rot=rot)


# Waymo keypoints.KeypointType -> skeleton joint (the labels cover no pelvis, spine or hands).
HKP_TO_JOINT: dict[int, str] = {
    5: "L_Shoulder", 6: "L_Elbow", 7: "L_Wrist", 8: "L_Hip", 9: "L_Knee", 10: "L_Ankle",
    13: "R_Shoulder", 14: "R_Elbow", 15: "R_Wrist", 16: "R_Hip", 17: "R_Knee", 18: "R_Ankle",
    20: "Head",
}
def read_lidar_hkp(seg_dir: Path, ped: str) -> Track | None:
    """The pedestrian's lidar_hkp labels as a 30 Hz track (labelled frames only), or None.

    Reads ingest's HKP_LIDAR table (long form, one row per keypoint): `t` (s, the shared time
    base), `laser_object_id`, `type` (Waymo KeypointType), `x`, `y`, `z` (world frame, m).
    """
    path = HKP_LIDAR.path(seg_dir)
    if not path.exists():
        return None
    need = ["t", "laser_object_id", "type", "x", "y", "z"]
    table = read_parquet(path)
    missing = [c for c in need if c not in table.column_names]
    if missing:
        raise InputError(f"{path}: missing columns {missing} (expected {need})")
    table = table.select(need).filter(pc.equal(table["laser_object_id"], ped))
    if table.num_rows == 0:
        return None
    t_rows = table["t"].to_numpy()
    t, rows = np.unique(t_rows, return_inverse=True)
    joints = np.zeros((len(t), SKELETON.num_joints, 3))
    valid = np.zeros((len(t), SKELETON.num_joints), dtype=bool)
    types = table["type"].to_numpy().astype(int)
    xyz = np.stack([table[c].to_numpy().astype(float) for c in ("x", "y", "z")], axis=1)
    for row, kp, p in zip(rows, types, xyz):
        if kp in HKP_TO_JOINT and np.all(np.isfinite(p)):
            j = SKELETON.index(HKP_TO_JOINT[kp])
            joints[row, j] = p
            valid[row, j] = True
    return Track(t, joints, valid)


def read_pedestrian(seg_dir: Path, log_dir: Path, segment: str, ped: str, prefer_reference: str = "auto") -> PedestrianData:
    """All of one pedestrian's inputs; a missing pose3d reference is an error, the rest optional.
    The lidar_hkp labels are read where `prefer_reference` may pick them (see references.py)."""
    reference = clip_track(read_reference(seg_dir, ped))
    conf = read_reference_conf(seg_dir, ped)
    if conf is not None and conf.shape != reference.joints.shape[:2]:
        raise InputError(f"{REFERENCE.path(seg_dir, ped)}: 'conf' has shape {conf.shape}, expected {reference.joints.shape[:2]}")
    mask = mask_on_reference(seg_dir, ped, reference.t) if MASK.path(seg_dir, ped).exists() else None
    sims = {}
    for variant in SIM_VARIANTS:
        sim_path = SIM.path(seg_dir, ped, variant=variant)
        if sim_path.exists():
            sims[variant] = read_sim(sim_path)
    gt_path = ground_truth_clip_path(log_dir, segment, ped)
    ground_truth = None
    if gt_path.exists():
        gt_clip, gt_joints = read_ground_truth_joints(gt_path)
        ground_truth = clip_track(gt_clip, origin_shift(seg_dir), gt_joints)
    hkp = None
    if prefer_reference == "lidar_hkp" or (prefer_reference == "auto" and ground_truth is None):
        hkp = read_lidar_hkp(seg_dir, ped)
    return PedestrianData(ped, reference, conf, mask, sims, ground_truth, hkp)


def list_pedestrians(seg_dir: Path, only: list[str] | None = None) -> list[str]:
    """Pedestrians with a pose3d reference (sorted): those of ingest/segment.json when it exists
    (so a stale folder of an earlier run is not scored), restricted to `only` when given."""
    found = sorted(name_of(p.parent.name, "pedestrian") for p in (seg_dir / REFERENCE.stage).glob(f"*/{REFERENCE.name}")
                   if is_path_component(p.parent.name))
    if SEGMENT.path(seg_dir).exists():
        listed = read_segment(seg_dir).get("pedestrians", [])
        ids = {str(p["id"]) if isinstance(p, dict) else str(p) for p in listed}
        found = [p for p in found if p in ids]
    return [p for p in found if not only or p in only]


# Per-pedestrian artefacts before the reference, in stage order: the first one missing says where
# a pedestrian that evaluate cannot score stopped.
UPSTREAM = (TRACK, KEYPOINTS, REFERENCE)


def left_out_pedestrians(seg_dir: Path, scored: list[str], only: list[str] | None = None) -> dict[str, str]:
    """Pedestrians ingest/segment.json lists (restricted to `only`) that are not in `scored`,
    each with the first per-pedestrian artefact it lacks and the log of the job that should have made it."""
    if not SEGMENT.path(seg_dir).exists():
        return {}
    listed = {str(p["id"]) if isinstance(p, dict) else str(p) for p in read_segment(seg_dir).get("pedestrians", [])}
    out: dict[str, str] = {}
    for ped in sorted(listed - set(scored)):
        if only and ped not in only:
            continue
        folder = path_component(ped, "pedestrian id")
        first = next((a for a in UPSTREAM if not a.path(seg_dir, ped).exists()), UPSTREAM[-1])
        out[ped] = f"no {first.stage}/{folder}/{first.name}; see logs/{seg_dir.name}/{first.stage}/{folder}.log"
    return out


def read_terrain(seg_dir: Path, log_dir: Path, segment: str) -> tuple[HeightGrid, str]:
    """The run's terrain (what the simulator stood on), else the log's ground-truth terrain."""
    run_grid = HEIGHTGRID.path(seg_dir)
    if run_grid.exists():
        return HeightGrid.load(run_grid), f"{HEIGHTGRID.stage}/{HEIGHTGRID.name}"
    gt_grid = ground_truth_terrain_path(log_dir, segment)
    if gt_grid.exists():
        grid, shift = HeightGrid.load(gt_grid), origin_shift(seg_dir)
        moved = HeightGrid((grid.origin[0] - shift[0], grid.origin[1] - shift[1]), grid.cell, grid.heights - shift[2], grid.observed)
        return moved, "ground_truth terrain.npz (origin-shifted)"
    raise InputError(f"{run_grid}: file not found (and no ground-truth terrain)")
