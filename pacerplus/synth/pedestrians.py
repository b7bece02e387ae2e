"""Pedestrians as kinematic (mocap) humanoids: one mocap body per skeleton joint, coloured by part.

The bodies carry the pedestrian's skeleton's shapes (the mean skeleton's, or its own body's from
synth/bodies.py) in each joint's own frame, so placing body j at the clip's world joint
position/rotation on that skeleton reproduces the motion exactly (no physics involved).
"""

from __future__ import annotations

import mujoco
import numpy as np

from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON, Skeleton, fk_numpy
from pacerplus.synth.looks import add_clothing_materials, clothing

PED_GROUP = 2

_SHIRT = {"Torso", "Spine", "Chest", "L_Thorax", "R_Thorax", "L_Shoulder", "R_Shoulder"}
_SLEEVE = {"L_Elbow", "R_Elbow"}
_SKIN = {"Neck", "Head", "L_Wrist", "R_Wrist", "L_Hand", "R_Hand"}
_SHOES = {"L_Ankle", "R_Ankle", "L_Toe", "R_Toe"}


def part_of(joint: str, palette: dict) -> str:
    """The palette entry (shirt, skin, shoes, trousers) a joint's shape wears."""
    if joint in _SHIRT:
        return "shirt"
    if joint in _SLEEVE:
        return "shirt" if palette["sleeves"] == "long" else "skin"
    if joint in _SKIN:
        return "skin"
    if joint in _SHOES:
        return "shoes"
    return "trousers"


def part_colour(joint: str, palette: dict) -> tuple[float, float, float]:
    """The clothing colour of a joint's shape."""
    return palette[part_of(joint, palette)]


def body_name(ped_id: str, joint: str) -> str:
    return f"ped/{ped_id}/{joint}"


def add_pedestrian(spec: mujoco.MjSpec, ped_id: str, palette_seed: int, skeleton: Skeleton = SKELETON,
                   textured: bool = False) -> list[str]:
    """Add one pedestrian's 24 mocap bodies (plus hair) to the spec, shaped as `skeleton`; returns
    the body names. `textured`: patterned shirt and trousers from a varied palette (looks.clothing)."""
    palette = clothing(palette_seed, varied=textured)
    materials = add_clothing_materials(spec, f"ped/{ped_id}", palette) if textured else {}
    names = []
    for j, joint in enumerate(skeleton.names):
        name = body_name(ped_id, joint)
        body = spec.worldbody.add_body(name=name, mocap=True)
        shape = skeleton.geoms[j]
        part = part_of(joint, palette)
        common = dict(group=PED_GROUP, rgba=[*palette[part], 1.0], contype=0, conaffinity=0)
        if part in materials:  # the texture carries the colours (a geom rgba would tint it)
            common.update(rgba=[1.0, 1.0, 1.0, 1.0], material=materials[part])
        if "sphere" in shape:
            body.add_geom(name=f"{name}/shape", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[shape["sphere"], 0, 0], **common)
        elif "capsule" in shape:
            body.add_geom(name=f"{name}/shape", type=mujoco.mjtGeom.mjGEOM_CAPSULE, size=[shape["r"], 0, 0],
                          fromto=list(map(float, shape["capsule"])), **common)
        else:
            box = shape["box"]
            body.add_geom(name=f"{name}/shape", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(box["size"]),
                          pos=list(box["pos"]), **common)
        if joint == "Head":  # hair: a cap over the back and top of the head
            r = float(shape["sphere"])
            k = r / float(SKELETON.geoms[j]["sphere"])  # the head's size relative to the mean skeleton's
            body.add_geom(name=f"{name}/hair", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                          size=[r * 0.98, r * 1.02, r * 0.9], pos=[-0.025 * k, 0, 0.03 * k],
                          **{**common, "rgba": [*palette["hair"], 1.0]})
        names.append(name)
    return names


def pedestrian_mocap_ids(model: mujoco.MjModel, ped_id: str) -> np.ndarray:
    """[24] mocap indices of a pedestrian's joint bodies, in skeleton order."""
    ids = []
    for joint in SKELETON.names:
        bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, body_name(ped_id, joint))
        ids.append(model.body_mocapid[bid])
    return np.array(ids, dtype=int)


class PosedClip:
    """World joint positions/rotations of a clip on a skeleton, precomputed for fast per-frame posing."""

    def __init__(self, clip: MotionClip, skeleton: Skeleton = SKELETON) -> None:
        self.clip = clip
        self.skeleton = skeleton
        pos, rot = fk_numpy(clip.root_pos, clip.local_quat, skeleton)
        self.positions = pos  # [T, 24, 3]
        self.rotations = rot  # [T, 24, 4] wxyz

    def frame_at(self, t: float) -> int:
        """Index of the clip frame at time t (clamped to the clip)."""
        k = int(round((t - self.clip.t0) * self.clip.fps))
        return int(np.clip(k, 0, self.clip.num_frames - 1))


def pose_pedestrian(data: mujoco.MjData, mocap_ids: np.ndarray, posed: PosedClip, frame: int) -> None:
    data.mocap_pos[mocap_ids] = posed.positions[frame]
    data.mocap_quat[mocap_ids] = posed.rotations[frame]
