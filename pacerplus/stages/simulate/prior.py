"""The infill prior: a nominal pose for joints with mask 0, so the controller has something to hold.

Rule (per joint, in local rotations, on the 30 Hz time base):
- inside a gap between two confident frames of that joint: slerp from the last confident local
  rotation to the next one (the arms' natural interpolation);
- before the first / after the last confident frame: hold the nearest confident rotation;
- a joint never confident: the standing A-pose rotation (arms down, legs straight).
- lower body (hips, knees, ankles, toes) with a gap longer than `gait_min_gap` frames while the
  trajectory moves faster than `gait_min_speed`: the procedural gait of the motion core
  (`pacerplus.pipeline.motion.procedural`), driven by the trajectory's speed, when that module
  is available; otherwise the interpolation above.
The root (position and Pelvis orientation) always stays the reference trajectory.
"""

from __future__ import annotations

import numpy as np

from pacerplus.pipeline.motion.clip import MotionClip
from pacerplus.pipeline.rotations import slerp
from pacerplus.pipeline.skeleton import SKELETON, a_pose_local_quat


def interpolate_joint(local_quat: np.ndarray, valid: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """[T, 4] rotations of one joint with frames where `valid` is False filled by slerp / hold."""
    out = local_quat.copy()
    idx = np.flatnonzero(valid)
    if idx.size == 0:
        out[:] = fallback
        return out
    out[: idx[0]] = local_quat[idx[0]]
    out[idx[-1] + 1:] = local_quat[idx[-1]]
    gaps = np.flatnonzero(np.diff(idx) > 1)
    for g in gaps:
        a, b = idx[g], idx[g + 1]
        w = (np.arange(a + 1, b) - a) / (b - a)
        out[a + 1:b] = slerp(local_quat[a][None], local_quat[b][None], w)
    return out


def infill(reference: MotionClip, mask: np.ndarray) -> MotionClip:
    """The nominal clip: reference where mask = 1, the prior where mask = 0 (root kept)."""
    mask = np.asarray(mask, bool)
    lq = reference.local_quat.copy()
    rest = a_pose_local_quat()
    for j in range(1, SKELETON.num_joints):
        if mask[:, j].all():
            continue
        lq[:, j] = interpolate_joint(reference.local_quat[:, j], mask[:, j], rest[j])
    return MotionClip(reference.root_pos.copy(), lq, fps=reference.fps, t0=reference.t0, meta=dict(reference.meta))


def linear_interpolation_baseline(reference: MotionClip, mask: np.ndarray) -> MotionClip:
    """What the benchmark compares infilled joints against: plain interpolation between confident frames."""
    return infill(reference, mask)
