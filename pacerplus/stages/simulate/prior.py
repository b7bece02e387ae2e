"""The infill prior: a nominal pose for joints with mask 0, so the controller has something to hold.

Rule (per joint, in local rotations, on the 30 Hz time base):
- inside a gap between two confident frames of that joint: slerp from the last confident local
  rotation to the next one (the arms' natural interpolation);
- before the first / after the last confident frame: hold the nearest confident rotation;
- a joint never confident: the standing A-pose rotation (arms down, legs straight).
- lower body (hips, knees, ankles, toes) in a gap of GAIT_MIN_GAP frames or more while the
  trajectory moves faster than GAIT_MIN_SPEED: the procedural gait of the motion core
  (`pacerplus.motion.procedural`) walked along the reference root's path at its mean
  speed, time-shifted (within one stride) so its leg pose best matches the last confident leg
  frame, slerp-blended in and out over BLEND frames; only the untrusted leg joints take it.
The root's xy always stays the reference trajectory. The Pelvis orientation does too where the
Pelvis is trusted and within MAX_TILT of upright; elsewhere it keeps only the reference's heading
(yaw about world z: the box track's, reliable) and stands upright, blended in and out over BLEND
frames (a perceived pelvis tilted 40-80 degrees is what an occluded body gives; no pedestrian
walks like that, and the search's upright term would ask the humanoid to copy it). The root
height stays the reference's where every leg joint is trusted and the Pelvis is kept; on frames
with an infilled leg joint or a replaced Pelvis it is set so that the nominal pose's lowest foot
point touches the terrain (the perceived height came from the perceived legs and pelvis, which
the infill replaced: a pedestrian whose hidden legs were estimated bent has a perceived pelvis far
too low to stand on), blended in and out over BLEND frames.
"""

from __future__ import annotations

import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import quat_apply, quat_inv, quat_mul, slerp, to_rotvec, yaw_of, yaw_quat
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, fk_numpy, foot_lowest_points

LEG_JOINTS = tuple(j for j in SKELETON.parts["lower"] if j != 0)
GAIT_MIN_GAP = 10  # frames: shorter lower-body gaps are interpolated
GAIT_MIN_SPEED = 0.3  # m/s: slower trajectories are interpolated
PHASE_WINDOW = 45  # frames of reference before the gap used to align the gait's phase
BLEND = 6  # frames of slerp from / to the reference at the gap's ends
MAX_TILT = np.radians(40.0)  # a Pelvis tilted further from upright is replaced even where trusted (walking: ~5-10 degrees)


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


def interpolate(reference: MotionClip, mask: np.ndarray) -> MotionClip:
    """Every mask-0 joint-frame by slerp between confident frames (hold at the ends, A-pose if never seen)."""
    mask = np.asarray(mask, bool)
    lq = reference.local_quat.copy()
    rest = a_pose_local_quat()
    for j in range(1, SKELETON.num_joints):
        if not mask[:, j].all():
            lq[:, j] = interpolate_joint(reference.local_quat[:, j], mask[:, j], rest[j])
    return MotionClip(reference.root_pos.copy(), lq, fps=reference.fps, t0=reference.t0, meta=dict(reference.meta))


def leg_gaps(mask: np.ndarray) -> list[tuple[int, int]]:
    """Frame ranges [a, b) where any leg joint is untrusted, GAIT_MIN_GAP frames or longer."""
    hidden = ~mask[:, list(LEG_JOINTS)].all(axis=1)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hidden.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2]) if b - a >= GAIT_MIN_GAP]


def gait_legs(reference: MotionClip, a: int, b: int) -> np.ndarray | None:
    """[b - a, n_legs, 4] procedural-gait leg rotations for frames [a, b), phase-aligned with frame a - 1.

    The gait walks the reference root's xy path (extended past b along its last heading) at the
    path's mean speed; its time offset (within one gait period) is the one whose leg pose best
    matches the last confident leg frame. None when the trajectory is too slow.
    """
    from pacerplus.motion.procedural import PedestrianSpec, Style, generate

    fps = reference.fps
    lo = max(0, a - PHASE_WINDOW)
    xy = reference.root_pos[lo:b, :2]
    if len(xy) < 2:
        return None
    speed = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum() / ((len(xy) - 1) / fps))
    if speed < GAIT_MIN_SPEED:
        return None
    heading = xy[-1] - xy[-min(len(xy), 10)]
    heading = heading / max(np.linalg.norm(heading), 1e-9)
    path = [tuple(map(float, p)) for p in xy[::5]] + [tuple(map(float, xy[-1] + 3.0 * speed * heading))]
    period = int(round(2.0 * fps / max(1.4 * speed ** 0.5 * 1.3, 1.0)))  # generous bound on one stride
    spec = PedestrianSpec(path=path, speed=min(speed, 3.5), duration=(b - lo + period) / fps + 0.5,
                          start_speed=min(speed, 3.5), style=Style(), fps=fps)
    gait = generate(spec).local_quat[:, list(LEG_JOINTS)]
    legs = list(LEG_JOINTS)
    if a >= 1 and a - 1 >= lo:
        last = reference.local_quat[a - 1, legs]
        shifts = np.arange(0, min(period, len(gait) - (b - lo)))
        cand = gait[(a - 1 - lo) + shifts]  # [S, n_legs, 4]
        err = np.linalg.norm(to_rotvec(quat_mul(quat_inv(np.broadcast_to(last, cand.shape)), cand)), axis=-1).sum(axis=1)
        shift = int(shifts[int(np.argmin(err))])
    else:
        shift = 0
    return gait[(a - lo) + shift:(b - lo) + shift]


def grounded_height(root_pos: np.ndarray, local_quat: np.ndarray, terrain: HeightGrid | None) -> np.ndarray:
    """[T] root heights that put each frame's lowest foot point on the terrain (flat ground z = 0 without one)."""
    pos, quat = fk_numpy(root_pos, local_quat)
    low = foot_lowest_points(pos, quat)  # [T, 4, 3]
    lowest = low[np.arange(len(low)), low[..., 2].argmin(axis=1)]  # [T, 3]
    ground = np.zeros(len(low)) if terrain is None else terrain.height_at(lowest[:, :2])
    return root_pos[:, 2] + ground - lowest[:, 2]


def tilt(quat: np.ndarray) -> np.ndarray:
    """[T] angle (rad) between each rotation's z axis and world up."""
    up = quat_apply(quat, np.array([0.0, 0.0, 1.0]))
    return np.arccos(np.clip(up[..., 2], -1.0, 1.0))


def edge_weights(frames: np.ndarray) -> np.ndarray:
    """[T] 1 on the flagged frames, ramping down to 0 over BLEND frames on either side of each run."""
    flagged = np.asarray(frames, bool)
    w = flagged.astype(float)
    idx = np.flatnonzero(flagged)
    if idx.size == 0:
        return w
    dist = np.abs(np.arange(len(w))[:, None] - idx[None]).min(axis=1)  # frames to the nearest flagged frame
    return np.clip(1.0 - dist / (BLEND + 1), 0.0, 1.0)


def infill(reference: MotionClip, mask: np.ndarray, terrain: HeightGrid | None = None) -> MotionClip:
    """The nominal clip: reference where mask = 1, the prior where mask = 0 (an untrusted or implausibly
    tilted Pelvis stands upright on the reference heading), the root height grounded on frames with
    an infilled leg joint or a replaced Pelvis (`terrain`: None = flat ground at z = 0). See the module rule."""
    mask = np.asarray(mask, bool)
    nominal = interpolate(reference, mask)
    lq = nominal.local_quat
    legs = list(LEG_JOINTS)
    T = reference.num_frames
    for a, b in leg_gaps(mask):
        g = gait_legs(reference, a, b)
        if g is None or len(g) != b - a:
            continue
        w = np.ones(b - a)
        ramp = (np.arange(1, BLEND + 1)) / (BLEND + 1)
        if a > 0:
            w[:BLEND] = np.minimum(w[:BLEND], ramp[: min(BLEND, b - a)])
        if b < T:
            w[-BLEND:] = np.minimum(w[-BLEND:], ramp[::-1][-min(BLEND, b - a):])
        hidden = ~mask[a:b][:, legs]  # only the untrusted leg joint-frames take the gait
        blended = slerp(lq[a:b][:, legs], g, w[:, None])
        lq[a:b, legs] = np.where(hidden[..., None], blended, lq[a:b][:, legs])
    w_root = edge_weights(~mask[:, 0] | (tilt(lq[:, 0]) > MAX_TILT))
    near = w_root > 0  # frames near a replaced Pelvis: the others keep the reference's rotation exactly
    if near.any():
        lq[near, 0] = slerp(lq[near, 0], yaw_quat(yaw_of(lq[near, 0])), w_root[near])
    root = reference.root_pos.copy()
    w = np.maximum(edge_weights(~mask[:, legs].all(axis=1)), w_root)
    if w.any():
        root[:, 2] += w * (grounded_height(root, lq, terrain) - root[:, 2])
    return MotionClip(root, lq, fps=reference.fps, t0=reference.t0, meta=dict(reference.meta))


def linear_interpolation_baseline(reference: MotionClip, mask: np.ndarray) -> MotionClip:
    """What the benchmark compares infilled joints against: plain slerp between confident frames."""
    return interpolate(reference, mask)
