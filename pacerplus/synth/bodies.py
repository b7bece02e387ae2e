"""Each synthetic pedestrian's own body: segment lengths, widths and girth drawn from a seed.

A body is the mean skeleton (pacerplus/body/smpl24_skeleton.yaml) with each joint's offset and
shape scaled by its segment's factor, then one overall scale that gives the drawn standing height.
`fit_clip` moves a clip made for the mean skeleton onto the body: the pelvis keeps its path, its
height above the feet's ground scales with the body's standing pelvis height (lowered where a
planted foot would be out of the legs' reach), the upper body keeps its joint rotations, and the
legs are solved again (two-bone IK) onto the clip's planted feet, so the feet stay where the clip
put them (no sliding) with the soles on the ground.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from scipy.ndimage import gaussian_filter1d, maximum_filter1d
from scipy.spatial.transform import Rotation

from pacerplus.body.skeleton import (
    SKELETON,
    Skeleton,
    a_pose_local_quat,
    fk_numpy,
    foot_lowest_points,
    standing_root_height,
)
from pacerplus.core.rotations import from_scipy, to_scipy
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.ik import LEGS, TwoBoneChain, solve_two_bone_batch
from pacerplus.synth.spec import BodyVariation, Scenario

FACTORS = ("legs", "arms", "torso", "shoulders", "hips", "girth", "head")
PLANTED = 0.025  # m: a foot whose lowest point is this close to the ground is planted (reach cap)
REACH = 0.985  # planted ankles stay within this share of the leg's full length


@dataclass(frozen=True)
class Body:
    """One pedestrian's body: the drawn factors, the overall scale and the resulting skeleton."""

    height: float  # m, standing height (sole to the top of the head sphere, A-pose)
    factors: dict[str, float]  # FACTORS -> segment factor before the overall scale
    scale: float  # overall scale giving `height`
    skeleton: Skeleton

    def leg_length(self, side: str = "L") -> float:
        """Hip-to-ankle length (m) of the straight leg: thigh + shin offsets."""
        return leg_length(self.skeleton, side)

    def record(self) -> dict[str, Any]:
        """JSON-ready description (ground truth only): factors, scale, offsets and shapes per joint."""
        return {"standing_height": self.height, "scale": self.scale, "factors": dict(self.factors),
                "leg_length": self.leg_length(), "joint_names": list(self.skeleton.names),
                "offsets": self.skeleton.offsets.tolist(), "geoms": [_plain(g) for g in self.skeleton.geoms]}


def _plain(x: Any) -> Any:
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_plain(v) for v in x]
    return float(x) if isinstance(x, (float, np.floating, int, np.integer)) else x


def leg_length(skeleton: Skeleton, side: str = "L") -> float:
    return float(sum(np.linalg.norm(skeleton.offsets[skeleton.index(f"{side}_{j}")]) for j in ("Knee", "Ankle")))


# joint -> (factor of its offset per axis, factor of its shape's length, factor of its shape's radius)
def _factor_table(f: dict[str, float]) -> dict[str, tuple[tuple[float, float, float], float, float]]:
    one = (1.0, 1.0, 1.0)
    legs, arms, torso = (f["legs"],) * 3, (f["arms"],) * 3, (f["torso"],) * 3
    g, limb = f["girth"], f["girth"]
    table = {"Pelvis": (one, 1.0, g), "Torso": (torso, f["torso"], g), "Spine": (torso, f["torso"], g),
             "Chest": (torso, f["torso"], g), "Neck": (torso, f["head"], float(np.sqrt(g))),
             "Head": ((f["head"],) * 3, 1.0, f["head"])}
    for s in ("L", "R"):
        table.update({
            f"{s}_Hip": ((1.0, f["hips"], 1.0), f["legs"], limb), f"{s}_Knee": (legs, f["legs"], limb),
            f"{s}_Ankle": (legs, 1.0, 1.0), f"{s}_Toe": (one, 1.0, 1.0),
            f"{s}_Thorax": ((1.0, f["shoulders"], f["torso"]), f["shoulders"], g),
            f"{s}_Shoulder": ((f["shoulders"],) * 3, f["arms"], limb), f"{s}_Elbow": (arms, f["arms"], limb),
            f"{s}_Wrist": (arms, f["arms"], 1.0), f"{s}_Hand": (arms, 1.0, 1.0)})
    return table


def _scaled_geom(geom: dict, length: float, radius: float, scale: float) -> dict:
    if "sphere" in geom:
        return {"sphere": float(geom["sphere"]) * radius * scale}
    if "capsule" in geom:
        return {"capsule": [float(v) * length * scale for v in geom["capsule"]], "r": float(geom["r"]) * radius * scale}
    box = geom["box"]
    return {"box": {"pos": [float(v) * scale for v in box["pos"]], "size": [float(v) * scale for v in box["size"]]}}


def body_skeleton(factors: dict[str, float], scale: float = 1.0, base: Skeleton = SKELETON) -> Skeleton:
    """The mean skeleton with each segment scaled by its factor, then everything by `scale`."""
    table = _factor_table(factors)
    offsets = np.array(base.offsets, float)
    geoms = []
    for j, name in enumerate(base.names):
        off, length, radius = table[name]
        offsets[j] = offsets[j] * np.asarray(off) * scale
        geoms.append(_scaled_geom(base.geoms[j], length, radius, scale))
    return replace(base, offsets=offsets, geoms=tuple(geoms))


def standing_height(skeleton: Skeleton) -> float:
    """Sole-to-top-of-head height (m) of the skeleton standing upright in the A-pose."""
    lq = a_pose_local_quat(skeleton=skeleton)
    pos, _ = fk_numpy(np.array([[0.0, 0.0, standing_root_height(lq, skeleton)]]), lq[None], skeleton)
    head = skeleton.index("Head")
    return float(pos[0, head, 2] + skeleton.geoms[head]["sphere"])


def sample_body(variation: BodyVariation, seed: int) -> Body:
    """A body drawn (uniformly within `variation`'s ranges) from a pedestrian's seed."""
    rng = np.random.default_rng([int(seed) % (1 << 63), 0xB0D7])  # a stream of its own: palettes stay as they were
    height = float(rng.uniform(*variation.height))
    factors = {k: float(rng.uniform(*getattr(variation, k))) for k in FACTORS}
    scale = height / standing_height(body_skeleton(factors))
    return Body(height=height, factors=factors, scale=scale, skeleton=body_skeleton(factors, scale))


def scenario_bodies(scenario: Scenario) -> list[Body | None]:
    """Each pedestrian's body (None = the mean skeleton, when the scenario's bodies do not vary)."""
    if scenario.bodies is None:
        return [None] * len(scenario.pedestrians)
    return [sample_body(scenario.bodies, p.palette_seed) for p in scenario.pedestrians]


def skeleton_of(body: Body | None) -> Skeleton:
    return SKELETON if body is None else body.skeleton


@dataclass(frozen=True)
class _Leg(TwoBoneChain):
    """A leg chain with the body's own thigh and shin (TwoBoneChain reads the mean skeleton's)."""

    thigh: tuple[float, float, float] = (0.0, 0.0, 0.0)
    shin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def upper(self) -> np.ndarray:
        return np.asarray(self.thigh, float)

    @property
    def lower(self) -> np.ndarray:
        return np.asarray(self.shin, float)


def _leg(skeleton: Skeleton, side: str) -> _Leg:
    c = LEGS[side]
    return _Leg(c.first, c.mid, c.end, c.hinge_axis, c.flex_sign, c.pole_axis,
                thigh=tuple(skeleton.offsets[c.mid]), shin=tuple(skeleton.offsets[c.end]))


def _sole_centre(skeleton: Skeleton, j: int) -> np.ndarray:
    box = skeleton.geoms[j]["box"]
    return np.asarray(box["pos"], float) - np.array([0.0, 0.0, box["size"][2]])


def fit_clip(clip: MotionClip, body: Body, ground) -> MotionClip:
    """The clip (made for the mean skeleton) on `body`: same path, planted feet and upper-body rotations.

    `ground(x, y)` is the terrain height. The returned clip's rotations are the body's own: FK on
    `body.skeleton` gives the body's joints; FK on the mean skeleton does not.
    """
    std = SKELETON
    skel = body.skeleton
    pos, quat = fk_numpy(clip.root_pos, clip.local_quat, std)
    T = clip.num_frames
    pelvis_rot = to_scipy(clip.local_quat[:, 0])
    low = foot_lowest_points(pos, quat, std)  # [T, 4, 3] L_Ankle, L_Toe, R_Ankle, R_Toe
    planted = np.abs(low[..., 2] - ground(low[..., 0], low[..., 1])) < PLANTED
    targets, foot_rots = {}, {}
    for side in ("L", "R"):
        a = std.index(f"{side}_Ankle")
        rot = to_scipy(quat[:, a])
        # the sole's centre stays put; the ankle sits above it at the body's (scaled) ankle height
        sole = pos[:, a] + rot.apply(_sole_centre(std, a))
        targets[side] = sole - rot.apply(_sole_centre(skel, a))
        foot_rots[side] = rot
    # pelvis: the clip's height above the feet's ground, times the body's standing pelvis height ratio
    feet_xy = np.concatenate([targets[s][:, None, :2] for s in ("L", "R")], axis=1)
    ground_ref = gaussian_filter1d(ground(feet_xy[..., 0], feet_xy[..., 1]).mean(axis=1), 5.0, mode="nearest")
    ratio = standing_root_height(a_pose_local_quat(skeleton=skel), skel) / standing_root_height(a_pose_local_quat(), std)
    root = clip.root_pos.copy()
    root[:, 2] = ground_ref + (clip.root_pos[:, 2] - ground_ref) * ratio
    cap = np.full(T, np.inf)
    for side, sides in (("L", (0, 1)), ("R", (2, 3))):
        leg = _leg(skel, side)
        hip_rel = pelvis_rot.apply(skel.offsets[leg.first])
        dxy = np.linalg.norm(root[:, :2] + hip_rel[:, :2] - targets[side][:, :2], axis=1)
        r = REACH * leg.max_reach
        side_cap = targets[side][:, 2] + np.sqrt(np.maximum(r * r - dxy * dxy, 0.0)) - hip_rel[:, 2]
        cap = np.where(planted[:, list(sides)].any(axis=1), np.minimum(cap, side_cap), cap)
    drop = np.where(np.isfinite(cap), np.maximum(root[:, 2] - cap, 0.0), 0.0)
    drop = gaussian_filter1d(maximum_filter1d(drop, 5, mode="nearest"), 1.5, mode="nearest")
    root[:, 2] = np.minimum(root[:, 2] - drop, cap)
    lq = clip.local_quat.copy()
    for side in ("L", "R"):
        leg = _leg(skel, side)
        hip = root + pelvis_rot.apply(skel.offsets[leg.first])
        fwd = foot_rots[side].apply([1.0, 0.0, 0.0])
        pole = np.stack([fwd[:, 0], fwd[:, 1], np.zeros(T)], axis=1) + 0.5 * pelvis_rot.apply([1.0, 0.0, 0.0])
        hip_l, knee_l, _ = solve_two_bone_batch(leg, hip, pelvis_rot, targets[side], pole)
        lq[:, leg.first] = from_scipy(hip_l, (T,))
        lq[:, leg.mid] = from_scipy(knee_l, (T,))
        lq[:, leg.end] = from_scipy((pelvis_rot * hip_l * knee_l).inv() * foot_rots[side], (T,))
    meta = {**clip.meta, "body": {"standing_height": body.height, "scale": body.scale, **body.factors}}
    return MotionClip(root, lq, fps=clip.fps, t0=clip.t0, meta=meta)



__all__ = ["Body", "FACTORS", "body_skeleton", "fit_clip", "leg_length", "sample_body", "scenario_bodies", "skeleton_of",
           "standing_height"]
