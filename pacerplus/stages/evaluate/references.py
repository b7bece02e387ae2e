"""Which reference a pedestrian is scored against, in order of preference:

1. `ground_truth`: the synthetic log's ground-truth clip (LOG/ground_truth/<segment>/pedestrians/<ped>.npz),
   all 24 joints, every frame.
2. `lidar_hkp`: Waymo's 3D human keypoint labels (ingest/hkp_lidar.parquet), on the 13 skeleton
   joints they map to, on the labelled log frames (10 Hz); root = the mid-point of the hips.
3. `tracked`: the pose3d reference itself on its trusted joints (mask = 1); the kinematic row is
   then 0 by construction and only the other rows say something.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.compute as pc

from pacerplus.core.artefacts import read_parquet
from pacerplus.core.errors import InputError
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.evaluate.inputs import FPS, PedestrianData, Track, frame_keys

REFERENCE_KINDS = ("ground_truth", "lidar_hkp", "tracked")

# Waymo keypoints.KeypointType -> skeleton joint (the labels cover no pelvis, spine or hands).
HKP_TO_JOINT: dict[int, str] = {
    5: "L_Shoulder", 6: "L_Elbow", 7: "L_Wrist", 8: "L_Hip", 9: "L_Knee", 10: "L_Ankle",
    13: "R_Shoulder", 14: "R_Elbow", 15: "R_Wrist", 16: "R_Hip", 17: "R_Knee", 18: "R_Ankle",
    20: "Head",
}
HIPS = (SKELETON.index("L_Hip"), SKELETON.index("R_Hip"))


@dataclass(frozen=True)
class Reference:
    kind: str  # one of REFERENCE_KINDS
    track: Track  # joints + valid [T, 24] (None = every joint-frame)
    joints_label: str  # what the table says it averages
    root: str  # "pelvis" or "mid_hips": the root for root-relative errors


def reference_root(joints: np.ndarray, root: str) -> np.ndarray:
    """[T, 3] the root used by root-relative metrics."""
    if root == "mid_hips":
        return 0.5 * (joints[:, HIPS[0]] + joints[:, HIPS[1]])
    return joints[:, 0]


def read_lidar_hkp(seg_dir: Path, ped: str) -> Track | None:
    """The pedestrian's lidar_hkp labels as a 30 Hz track (labelled frames only), or None.

    Reads ingest/hkp_lidar.parquet (long form, one row per keypoint): `t` (s, the shared time
    base), `laser_object_id`, `type` (Waymo KeypointType), `x`, `y`, `z` (world frame, m).
    """
    path = seg_dir / "ingest" / "hkp_lidar.parquet"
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


def select_reference(data: PedestrianData, seg_dir: Path, prefer: str = "auto") -> Reference:
    """The reference for one pedestrian (`prefer`: auto or one of REFERENCE_KINDS)."""
    if prefer not in ("auto", *REFERENCE_KINDS):
        raise InputError(f"evaluate.reference: '{prefer}' is not auto or one of {REFERENCE_KINDS}")
    if prefer in ("auto", "ground_truth") and data.ground_truth is not None:
        return Reference("ground_truth", data.ground_truth, "all 24 joints", "pelvis")
    if prefer in ("auto", "lidar_hkp"):
        hkp = read_lidar_hkp(seg_dir, data.pedestrian)
        if hkp is not None:
            names = ", ".join(SKELETON.names[j] for j in np.flatnonzero(hkp.valid.any(axis=0)))
            return Reference("lidar_hkp", hkp, f"the joints lidar_hkp labels ({names})", "mid_hips")
    if prefer != "auto" and prefer != "tracked":
        raise InputError(f"pedestrian {data.pedestrian}: no {prefer} reference found for evaluate.reference={prefer}")
    label = "trusted joint-frames (mask = 1)" if data.mask is not None else "all 24 joints"
    ref = data.reference
    return Reference("tracked", Track(ref.t, ref.joints, data.mask, rot=ref.rot), label, "pelvis")


def common_frames(tracks: list[Track], origin: float) -> np.ndarray:
    """The longest run of consecutive frame keys present in every track (differences over
    frames, as in Vel and Accel, must not jump a gap)."""
    keys = frame_keys(tracks[0].t, origin)
    for tr in tracks[1:]:
        keys = np.intersect1d(keys, frame_keys(tr.t, origin))
    if len(keys) == 0:
        return keys
    runs = np.split(keys, np.flatnonzero(np.diff(keys) != 1) + 1)
    return max(runs, key=len)


def on_frames(track: Track, keys: np.ndarray, origin: float) -> Track:
    """`track` placed on the frames `keys` (from `origin`): frames it lacks hold zeros and are
    not valid."""
    own = frame_keys(track.t, origin)
    idx = np.searchsorted(own, keys)
    idx_c = np.minimum(idx, max(len(own) - 1, 0))
    present = (idx < len(own)) & (own[idx_c] == keys) if len(own) else np.zeros(len(keys), bool)
    joints = np.where(present[:, None, None], track.joints[idx_c], 0.0)
    valid = np.broadcast_to(present[:, None], joints.shape[:2]).copy()
    if track.valid is not None:
        valid &= track.valid[idx_c]
    fall = None if track.fall is None else np.where(present, track.fall[idx_c], False)
    rot = None if track.rot is None else np.where(present[:, None, None], track.rot[idx_c], np.array([1.0, 0.0, 0.0, 0.0]))
    return Track(origin + keys / FPS, joints, valid, fall, rot)


__all__ = ["FPS", "REFERENCE_KINDS", "Reference", "common_frames", "on_frames", "read_lidar_hkp", "reference_root", "select_reference"]
