"""Upper-body gestures layered over locomotion inside a time window, with a body-part mask.

Each gesture gives local rotations for the joints in its mask as a function of time, computed in
the Chest frame (arm poses by two-bone IK on hand targets), so it composes with any locomotion:
inside the window the gesture's joints replace the locomotion's, blending in and out by slerp.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.motion.ik import ARMS, solve_two_bone
from pacerplus.core.rotations import from_scipy, slerp
from pacerplus.body.skeleton import SKELETON

ARM_JOINTS = ("Thorax", "Shoulder", "Elbow", "Wrist", "Hand")
HEAD_JOINTS = ("Neck", "Head")


@dataclass(frozen=True)
class Gesture:
    """A gesture `name` active from t0 to t1 (s, clip time), blending in/out over `blend` s."""

    name: str
    t0: float
    t1: float
    blend: float = 0.3
    params: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict[str, Any], source: str = "gesture") -> "Gesture":
        unknown = set(d) - {"name", "t0", "t1", "blend", "params"}
        if unknown or "name" not in d or "t0" not in d or "t1" not in d:
            raise InputError(f"{source}: a gesture needs name, t0, t1 (optional blend, params); got keys {sorted(d)}")
        if d["name"] not in GESTURES:
            raise InputError(f"{source}: unknown gesture {d['name']!r}; expected one of {sorted(GESTURES)}")
        if float(d["t1"]) <= float(d["t0"]):
            raise InputError(f"{source}: gesture {d['name']!r} needs t1 > t0")
        return cls(str(d["name"]), float(d["t0"]), float(d["t1"]), float(d.get("blend", 0.3)), dict(d.get("params", {})))


def _chest_frame_points() -> dict[str, np.ndarray]:
    off = SKELETON.offsets
    idx = SKELETON.index
    pts = {}
    for side in ("L", "R"):
        pts[f"{side}_Shoulder"] = off[idx(f"{side}_Thorax")] + off[idx(f"{side}_Shoulder")]
    pts["Head"] = off[idx("Neck")] + off[idx("Head")]
    pts["Pelvis"] = -(off[idx("Chest")] + off[idx("Spine")] + off[idx("Torso")])
    return pts


_PTS = _chest_frame_points()


def _mirror(v: np.ndarray, side: str) -> np.ndarray:
    """Vectors given for the right side, mirrored (y -> -y) for the left."""
    v = np.array(v, float)
    if side == "L":
        v[..., 1] *= -1
    return v


def _arm_pose(side: str, targets: np.ndarray, pole: np.ndarray) -> dict[int, np.ndarray]:
    """Local rotations [T,4] for Thorax (identity), Shoulder, Elbow, Wrist, Hand reaching wrist `targets` [T,3] (Chest frame)."""
    chain = ARMS[side]
    T = len(targets)
    shoulder = _PTS[f"{side}_Shoulder"]
    sh = np.empty((T, 4))
    el = np.empty((T, 4))
    for k in range(T):
        f, m, _ = solve_two_bone(chain, shoulder, Rotation.identity(), targets[k], pole[k] if pole.ndim == 2 else pole)
        sh[k] = from_scipy(f)[0]
        el[k] = from_scipy(m)[0]
    ident = np.tile([1.0, 0, 0, 0], (T, 1))
    idx = SKELETON.index
    return {
        idx(f"{side}_Thorax"): ident,
        idx(f"{side}_Shoulder"): sh,
        idx(f"{side}_Elbow"): el,
        idx(f"{side}_Wrist"): ident.copy(),
        idx(f"{side}_Hand"): ident.copy(),
    }


def _head_pose(yaw: np.ndarray, pitch: np.ndarray) -> dict[int, np.ndarray]:
    """Neck 40 % / Head 60 % of a yaw and pitch (rad, positive pitch = looking down)."""
    out = {}
    for name, share in (("Neck", 0.4), ("Head", 0.6)):
        rot = Rotation.from_euler("zy", np.stack([yaw * share, pitch * share], axis=1))
        out[SKELETON.index(name)] = from_scipy(rot)
    return out


def gesture_side(name: str, params: dict[str, Any]) -> str:
    """"L" or "R": the side a gesture acts on (a _left / _right name, else params["side"], default right)."""
    if name.endswith("_left"):
        return "L"
    if name.endswith("_right"):
        return "R"
    return "L" if str(params.get("side", "right")).lower().startswith("l") else "R"


def wave(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    freq = float(params.get("frequency", 1.6))
    amp = float(params.get("amplitude", 0.10))
    base = _PTS[f"{side}_Shoulder"] + _mirror([0.10, -0.16, 0.36], side)
    targets = base[None] + _mirror(np.stack([np.zeros_like(t), amp * np.sin(2 * np.pi * freq * t), np.zeros_like(t)], 1), side)
    return _arm_pose(side, targets, _mirror([0.0, -1.0, -0.8], side))


def phone_call(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    target = _PTS["Head"] + _mirror([0.03, -0.11, -0.06], side)
    out = _arm_pose(side, np.tile(target, (len(t), 1)), _mirror([0.3, -0.5, -1.0], side))
    return out


def point(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    az = np.deg2rad(float(params.get("azimuth_deg", 30.0)))  # away from forward, towards the pointing side
    el = np.deg2rad(float(params.get("elevation_deg", 10.0)))
    d = np.array([np.cos(az) * np.cos(el), -np.sin(az) * np.cos(el), np.sin(el)])
    target = _PTS[f"{side}_Shoulder"] + _mirror(0.6 * d, side)
    return _arm_pose(side, np.tile(target, (len(t), 1)), _mirror([0.0, -0.3, -1.0], side))


def carry_bag(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    target = _PTS[f"{side}_Shoulder"] + _mirror([0.0, -0.10, -0.55], side)
    return _arm_pose(side, np.tile(target, (len(t), 1)), _mirror([-0.3, -1.0, 0.0], side))


def hands_in_pockets(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for s in ("L", "R"):
        target = _PTS["Pelvis"] + _mirror([0.07, -0.17, 0.02], s)
        out.update(_arm_pose(s, np.tile(target, (len(t), 1)), _mirror([-1.0, -1.0, 0.0], s)))
    return out


def check_phone(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    out: dict[int, np.ndarray] = {}
    for s in ("L", "R"):
        target = np.array([0.30, 0.0, -0.05]) + _mirror([0.0, -0.05, 0.0], s)
        out.update(_arm_pose(s, np.tile(target, (len(t), 1)), _mirror([0.0, -0.6, -1.0], s)))
    out.update(_head_pose(np.zeros_like(t), np.full_like(t, float(params.get("head_pitch", 0.6)))))
    return out


def look_around(t: np.ndarray, side: str, params: dict[str, Any]) -> dict[int, np.ndarray]:
    period = float(params.get("period", 3.0))
    amp = np.deg2rad(float(params.get("amplitude_deg", 55.0)))
    yaw = amp * np.sin(2 * np.pi * t / period)
    return _head_pose(yaw, np.full_like(t, -0.05))


GestureFn = Callable[[np.ndarray, str, dict[str, Any]], dict[int, np.ndarray]]
GESTURES: dict[str, GestureFn] = {
    "wave": wave,
    "wave_left": wave,
    "wave_right": wave,
    "phone_call": phone_call,
    "phone_call_left": phone_call,
    "phone_call_right": phone_call,
    "point": point,
    "point_left": point,
    "point_right": point,
    "carry_bag": carry_bag,
    "carry_bag_left": carry_bag,
    "carry_bag_right": carry_bag,
    "hands_in_pockets": hands_in_pockets,
    "check_phone": check_phone,
    "look_around": look_around,
}


def gesture_mask(g: Gesture) -> np.ndarray:
    """[24] bool: the joints gesture `g` drives."""
    m = np.zeros(SKELETON.num_joints, bool)
    m[list(GESTURES[g.name](np.zeros(1), gesture_side(g.name, g.params), g.params))] = True
    return m


def blend_weight(times: np.ndarray, g: Gesture) -> np.ndarray:
    """[T] in [0, 1]: 0 outside [t0, t1], smoothstep ramps of `blend` s inside both ends."""
    b = max(min(g.blend, 0.5 * (g.t1 - g.t0)), 1e-6)
    u = np.minimum((times - g.t0) / b, (g.t1 - times) / b)
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3 - 2 * u)


def apply_gestures(times: np.ndarray, local_quat: np.ndarray, gestures: list[Gesture]) -> np.ndarray:
    """Layer gestures (in order) over local_quat [T,24,4]: masked joints slerp towards the gesture's pose."""
    out = np.array(local_quat, float)
    for g in gestures:
        if g.name not in GESTURES:
            raise InputError(f"unknown gesture {g.name!r}; expected one of {sorted(GESTURES)}")
        w = blend_weight(times, g)
        active = np.flatnonzero(w > 0)
        if len(active) == 0:
            continue
        pose = GESTURES[g.name](times[active] - g.t0, gesture_side(g.name, g.params), g.params)
        for j, q in pose.items():
            out[active, j] = slerp(out[active, j], q, w[active])
    return out
