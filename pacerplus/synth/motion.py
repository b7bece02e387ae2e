"""Pedestrian motions for a scenario: a MotionClip at 30 Hz in the world frame per PedestrianSpec.

Uses the body team's procedural generator (`pacerplus.pipeline.motion.procedural`) when it is
installed; until then a small built-in kinematic gait: the root follows the path at the given
speed (stops included), legs and arms swing with the distance walked, the pelvis follows the
terrain height, and gestures (wave, phone) override the right arm.
"""

from __future__ import annotations

import numpy as np

from pacerplus.pipeline.motion.clip import MotionClip
from pacerplus.pipeline.rotations import from_euler, quat_mul, yaw_quat
from pacerplus.pipeline.skeleton import SKELETON, a_pose_local_quat, standing_root_height
from pacerplus.synth.spec import PedestrianSpec

FPS = 30.0


def path_positions(path: np.ndarray, distance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """xy [T, 2] and heading [T] at arc lengths `distance` along a polyline (clamped at its end)."""
    if len(path) == 1:
        return np.repeat(path, len(distance), axis=0), np.zeros(len(distance))
    seg = np.diff(path, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    d = np.clip(distance, 0.0, cum[-1])
    xy = np.stack([np.interp(d, cum, path[:, k]) for k in range(2)], axis=1)
    idx = np.clip(np.searchsorted(cum, d, side="right") - 1, 0, len(seg) - 1)
    heading = np.unwrap(np.arctan2(seg[idx, 1], seg[idx, 0]))
    return xy, heading


def speed_profile(spec: PedestrianSpec, t: np.ndarray) -> np.ndarray:
    """Walking speed at times t: 0 before start_time and during stops, eased in and out."""
    v = np.where(t >= spec.start_time, spec.speed, 0.0)
    for start, dur in spec.stops:
        v = np.where((t >= start) & (t < start + dur), 0.0, v)
    kernel = np.ones(15) / 15.0  # 0.5 s easing at 30 Hz
    return np.convolve(np.pad(v, 7, mode="edge"), kernel, mode="valid")


def _smooth(x: np.ndarray, n: int) -> np.ndarray:
    kernel = np.ones(n) / n
    return np.convolve(np.pad(x, n // 2, mode="edge"), kernel, mode="valid")[: len(x)]


def _gesture_weight(spec: PedestrianSpec, name: str, t: np.ndarray) -> np.ndarray:
    w = np.zeros_like(t)
    for g, a, b in spec.gestures:
        if g == name:
            w = np.maximum(w, np.clip(np.minimum(t - a, b - t) / 0.4, 0.0, 1.0))
    return w


def builtin_clip(spec: PedestrianSpec, duration: float, t0: float, ground) -> MotionClip:
    """The built-in kinematic gait for one pedestrian (see the module docstring)."""
    n = int(round(duration * FPS)) + 1
    t = np.arange(n) / FPS
    run = spec.style == "run"
    speed = speed_profile(spec, t) if spec.style != "stand" else np.zeros(n)
    dist = np.concatenate([[0.0], np.cumsum((speed[1:] + speed[:-1]) / 2 / FPS)])
    path = np.asarray(spec.path, float)
    if len(path) > 1:  # stand still once the path's end is reached
        dist = np.minimum(dist, float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()))
        speed = np.gradient(dist) * FPS
    xy, heading = path_positions(path, dist)
    heading = _smooth(heading, 9)
    stride = 2.4 if run else 1.4  # m per gait cycle (two steps)
    phase = 2 * np.pi * dist / stride
    amp = np.clip(speed / (3.0 if run else 1.2), 0.0, 1.0)
    base = a_pose_local_quat(arm_down_deg=80.0 if not run else 70.0, elbow_deg=15.0 if not run else 70.0)
    q = np.repeat(base[None], n, axis=0)
    J = SKELETON.index
    deg = np.pi / 180
    hip_amp, knee_amp, arm_amp = (40, 70, 35) if run else (25, 35, 20)
    for side, sgn in (("L", 1.0), ("R", -1.0)):
        ph = phase + (0.0 if side == "L" else np.pi)
        hip = -hip_amp * deg * amp * np.sin(ph)  # negative about y = thigh forward
        knee = knee_amp * deg * amp * np.clip(np.sin(ph - 1.2), 0.0, None) + 3 * deg
        ankle = 10 * deg * amp * np.sin(ph - 0.6)
        q[:, J(f"{side}_Hip")] = from_euler("y", hip[:, None])
        q[:, J(f"{side}_Knee")] = from_euler("y", knee[:, None])
        q[:, J(f"{side}_Ankle")] = from_euler("y", ankle[:, None])
        swing = arm_amp * deg * amp * np.sin(ph + np.pi)  # arms opposite to the same-side leg
        q[:, J(f"{side}_Shoulder")] = quat_mul(from_euler("y", -swing[:, None]), base[J(f"{side}_Shoulder")][None])
    lean = (12 if run else 4) * deg * amp
    q[:, J("Torso")] = from_euler("y", lean[:, None])
    # Gestures on the right arm.
    wave = _gesture_weight(spec, "wave", t)
    phone = _gesture_weight(spec, "phone", t)
    rs, re = J("R_Shoulder"), J("R_Elbow")
    wave_sh = from_euler("xy", np.stack([(-75 + 15 * np.sin(2 * np.pi * 1.5 * t)) * deg, -10 * deg * np.ones(n)], 1))
    wave_el = from_euler("z", (40 + 25 * np.sin(2 * np.pi * 1.5 * t))[:, None] * deg)
    phone_sh = from_euler("xy", np.array([70 * deg, -35 * deg]))
    phone_el = from_euler("z", [140 * deg])
    from pacerplus.pipeline.rotations import slerp

    q[:, rs] = slerp(slerp(q[:, rs], wave_sh, wave), np.broadcast_to(phone_sh, q[:, rs].shape), phone)
    q[:, re] = slerp(slerp(q[:, re], wave_el, wave), np.broadcast_to(phone_el, q[:, re].shape), phone)
    q[:, 0] = yaw_quat(heading)
    ground_z = _smooth(ground(xy[:, 0], xy[:, 1]), 7)
    bob = 0.02 * amp * np.cos(2 * phase)
    z = standing_root_height(base) + ground_z + bob - (0.05 if run else 0.0) * amp
    root = np.concatenate([xy, z[:, None]], axis=1)
    return MotionClip(root, q, fps=FPS, t0=t0, meta={"source": "synth builtin gait", "style": spec.style})


def pedestrian_clip(spec: PedestrianSpec, duration: float, t0: float, ground) -> MotionClip:
    """The pedestrian's world-frame MotionClip at 30 Hz over [t0, t0 + duration]."""
    return builtin_clip(spec, duration, t0, ground)
