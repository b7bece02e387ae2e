"""Pedestrians as kinematic (mocap) humanoids: one mocap body per skeleton joint, coloured by part.

The bodies carry the skeleton yaml's shapes in each joint's own frame, so placing body j at the
clip's world joint position/rotation reproduces the MotionClip exactly (no physics involved).
"""

from __future__ import annotations

import mujoco
import numpy as np

from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
from pacerplus.synth.looks import clothing

PED_GROUP = 2

_SHIRT = {"Torso", "Spine", "Chest", "L_Thorax", "R_Thorax", "L_Shoulder", "R_Shoulder"}
_SLEEVE = {"L_Elbow", "R_Elbow"}
_SKIN = {"Neck", "Head", "L_Wrist", "R_Wrist", "L_Hand", "R_Hand"}
_SHOES = {"L_Ankle", "R_Ankle", "L_Toe", "R_Toe"}


def part_colour(joint: str, palette: dict) -> tuple[float, float, float]:
    """The clothing colour of a joint's shape."""
    if joint in _SHIRT:
        return palette["shirt"]
    if joint in _SLEEVE:
        return palette["shirt"] if palette["sleeves"] == "long" else palette["skin"]
    if joint in _SKIN:
        return palette["skin"]
    if joint in _SHOES:
        return palette["shoes"]
    return palette["trousers"]


def body_name(ped_id: str, joint: str) -> str:
    return f"ped/{ped_id}/{joint}"


def add_pedestrian(spec: mujoco.MjSpec, ped_id: str, palette_seed: int) -> list[str]:
    """Add one pedestrian's 24 mocap bodies (plus hair) to the spec; returns the body names."""
    palette = clothing(palette_seed)
    names = []
    for j, joint in enumerate(SKELETON.names):
        name = body_name(ped_id, joint)
        body = spec.worldbody.add_body(name=name, mocap=True)
        shape = SKELETON.geoms[j]
        rgba = [*part_colour(joint, palette), 1.0]
        common = dict(group=PED_GROUP, rgba=rgba, contype=0, conaffinity=0)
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
            body.add_geom(name=f"{name}/hair", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID,
                          size=[r * 0.98, r * 1.02, r * 0.9], pos=[-0.025, 0, 0.03],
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
    """World joint positions/rotations of a clip, precomputed for fast per-frame posing."""

    def __init__(self, clip: MotionClip) -> None:
        self.clip = clip
        pos, rot = clip.fk()
        self.positions = pos  # [T, 24, 3]
        self.rotations = rot  # [T, 24, 4] wxyz

    def frame_at(self, t: float) -> int:
        """Index of the clip frame at time t (clamped to the clip)."""
        k = int(round((t - self.clip.t0) * self.clip.fps))
        return int(np.clip(k, 0, self.clip.num_frames - 1))


def pose_pedestrian(data: mujoco.MjData, mocap_ids: np.ndarray, posed: PosedClip, frame: int) -> None:
    data.mocap_pos[mocap_ids] = posed.positions[frame]
    data.mocap_quat[mocap_ids] = posed.rotations[frame]
