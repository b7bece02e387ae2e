"""Read what evaluate scores: per pedestrian the pose3d reference, its mask, the simulated
variants, plus the run's terrain and the log's ground truth (docs/INTERFACES.md, "Run directory"
and "Synthetic logs"). Every track carries its 30 Hz times; `frame_keys` turns them into
integers so tracks can be intersected exactly.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pacerplus.core.artefacts import read_json, read_npz
from pacerplus.core.errors import InputError
from pacerplus.core.names import is_path_component, name_of, path_component
from pacerplus.core.heightgrid import HeightGrid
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


def origin_shift(seg_dir: Path) -> np.ndarray:
    """[3] what ingest subtracted from the log's world frame (segment.json `origin_shift`; 0 without it).
    Run artefacts are in the shifted frame; the log's ground truth is not."""
    path = seg_dir / "ingest" / "segment.json"
    shift = read_json(path).get("origin_shift") if path.exists() else None
    return np.zeros(3) if shift is None else np.asarray(shift, dtype=float).reshape(3)


def clip_track(path: Path, shift: np.ndarray | None = None) -> Track:
    """A MotionClip file as a 30 Hz track, moved by -`shift` (log frame -> run frame)."""
    clip = MotionClip.load(path)
    if abs(clip.fps - FPS) > 1e-6:
        clip = clip.resample(FPS)
    joints, rot = clip.fk()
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


def read_mask(path: Path, ref_t: np.ndarray) -> np.ndarray:
    arrays, _ = read_npz(path)
    if "mask" not in arrays or "t" not in arrays:
        raise InputError(f"{path}: expected arrays 'mask' [T,24] and 't' [T]")
    mask = np.asarray(arrays["mask"], dtype=bool)
    if mask.ndim != 2 or mask.shape != (len(arrays["t"]), SKELETON.num_joints):
        raise InputError(f"{path}: 'mask' has shape {mask.shape}, expected [T,24] matching 't'")
    return _on_reference_frames(path, arrays["t"], mask, ref_t, "mask")


def read_sim(path: Path) -> Track:
    arrays, _ = read_npz(path)
    for key in ("joint_pos", "t"):
        if key not in arrays:
            raise InputError(f"{path}: missing array '{key}' (simulate/<ped>/<variant>/sim.npz)")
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


def read_pedestrian(seg_dir: Path, log_dir: Path, segment: str, ped: str) -> PedestrianData:
    """All of one pedestrian's inputs; a missing pose3d reference is an error, the rest optional."""
    folder = path_component(ped, "pedestrian id")
    ref_path = seg_dir / "pose3d" / folder / "reference.npz"
    reference = clip_track(ref_path)
    arrays, _ = read_npz(ref_path)
    conf = None
    if "conf" in arrays:
        conf = np.asarray(arrays["conf"], dtype=float)
        if conf.shape != reference.joints.shape[:2]:
            raise InputError(f"{ref_path}: 'conf' has shape {conf.shape}, expected {reference.joints.shape[:2]}")
    mask_path = seg_dir / "masks" / folder / "mask.npz"
    mask = read_mask(mask_path, reference.t) if mask_path.exists() else None
    sims = {}
    for variant in SIM_VARIANTS:
        sim_path = seg_dir / "simulate" / folder / variant / "sim.npz"
        if sim_path.exists():
            sims[variant] = read_sim(sim_path)
    gt_path = log_dir / "ground_truth" / segment / "pedestrians" / f"{folder}.npz"
    ground_truth = clip_track(gt_path, origin_shift(seg_dir)) if gt_path.exists() else None
    return PedestrianData(ped, reference, conf, mask, sims, ground_truth)


def list_pedestrians(seg_dir: Path, only: list[str] | None = None) -> list[str]:
    """Pedestrians with a pose3d reference (sorted): those of ingest/segment.json when it exists
    (so a stale folder of an earlier run is not scored), restricted to `only` when given."""
    found = sorted(name_of(p.parent.name, "pedestrian") for p in (seg_dir / "pose3d").glob("*/reference.npz")
                   if is_path_component(p.parent.name))
    seg_json = seg_dir / "ingest" / "segment.json"
    if seg_json.exists():
        listed = read_json(seg_json).get("pedestrians", [])
        ids = {str(p["id"]) if isinstance(p, dict) else str(p) for p in listed}
        found = [p for p in found if p in ids]
    return [p for p in found if not only or p in only]


# Per-pedestrian artefacts before the reference, in stage order: the first one missing says where
# a pedestrian that evaluate cannot score stopped.
UPSTREAM = (("ingest", "track.json"), ("keypoints", "keypoints.npz"), ("pose3d", "reference.npz"))


def left_out_pedestrians(seg_dir: Path, scored: list[str], only: list[str] | None = None) -> dict[str, str]:
    """Pedestrians ingest/segment.json lists (restricted to `only`) that are not in `scored`,
    each with the first per-pedestrian artefact it lacks and the log of the job that should have made it."""
    seg_json = seg_dir / "ingest" / "segment.json"
    if not seg_json.exists():
        return {}
    listed = {str(p["id"]) if isinstance(p, dict) else str(p) for p in read_json(seg_json).get("pedestrians", [])}
    out: dict[str, str] = {}
    for ped in sorted(listed - set(scored)):
        if only and ped not in only:
            continue
        folder = path_component(ped, "pedestrian id")
        stage, name = next(((st, n) for st, n in UPSTREAM if not (seg_dir / st / folder / n).exists()), UPSTREAM[-1])
        out[ped] = f"no {stage}/{folder}/{name}; see logs/{seg_dir.name}/{stage}/{folder}.log"
    return out


def read_terrain(seg_dir: Path, log_dir: Path, segment: str) -> tuple[HeightGrid, str]:
    """The run's terrain (what the simulator stood on), else the log's ground-truth terrain."""
    run_grid = seg_dir / "terrain" / "heightgrid.npz"
    if run_grid.exists():
        return HeightGrid.load(run_grid), "terrain/heightgrid.npz"
    gt_grid = log_dir / "ground_truth" / segment / "terrain.npz"
    if gt_grid.exists():
        grid, shift = HeightGrid.load(gt_grid), origin_shift(seg_dir)
        moved = HeightGrid((grid.origin[0] - shift[0], grid.origin[1] - shift[1]), grid.cell, grid.heights - shift[2], grid.observed)
        return moved, "ground_truth terrain.npz (origin-shifted)"
    raise InputError(f"{seg_dir / 'terrain' / 'heightgrid.npz'}: file not found (and no ground-truth terrain)")
