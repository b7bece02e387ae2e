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

import numpy as np

from pacerplus.core.errors import InputError
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.evaluate.inputs import FPS, PedestrianData, Track, frame_keys

REFERENCE_KINDS = ("ground_truth", "lidar_hkp", "tracked")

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


def select_reference(data: PedestrianData, prefer: str = "auto") -> Reference:
    """The reference for one pedestrian (`prefer`: auto or one of REFERENCE_KINDS); the lidar_hkp
    labels are `data.lidar_hkp` (inputs.read_pedestrian reads them where `prefer` may pick them)."""
    if prefer not in ("auto", *REFERENCE_KINDS):
        raise InputError(f"evaluate.reference: '{prefer}' is not auto or one of {REFERENCE_KINDS}")
    if prefer in ("auto", "ground_truth") and data.ground_truth is not None:
        return Reference("ground_truth", data.ground_truth, "all 24 joints", "pelvis")
    if prefer in ("auto", "lidar_hkp"):
        hkp = data.lidar_hkp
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


__all__ = ["FPS", "REFERENCE_KINDS", "Reference", "common_frames", "on_frames", "reference_root", "select_reference"]
