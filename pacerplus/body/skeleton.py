"""The 24-joint SMPL-compatible skeleton (mean shape) and its forward kinematics.

Loaded once from `smpl24_skeleton.yaml` (depth-first joint order, index 0 = Pelvis). Local
rotations are parent-relative (w, x, y, z) quaternions; index 0 is the Pelvis world rotation.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.core.paths import SKELETON_YAML
from pacerplus.core.rotations import from_euler, from_scipy, to_scipy

PART_NAMES = ("lower", "upper", "left_arm", "right_arm")

# Joint limits in degrees, per hinge axis (x, y, z), from the notes at the end of the yaml.
_LIMITS_DEG: dict[str, tuple[tuple[float, float], ...]] = {
    "Hip": ((-90, 90), (-90, 90), (-90, 90)),
    # Knee flexion bends the shin backwards: a positive rotation about y in this frame.
    "Knee": ((-5.6, 5.6), (0, 180), (-5.6, 5.6)),
    "Ankle": ((-45, 45), (-90, 90), (-45, 45)),
    "Toe": ((-5.6, 5.6), (-90, 90), (-5.6, 5.6)),
    "Torso": ((-60, 60),) * 3,
    "Spine": ((-60, 60),) * 3,
    "Chest": ((-60, 60),) * 3,
    "Neck": ((-60, 60),) * 3,
    "Head": ((-60, 60),) * 3,
    "Thorax": ((-30, 30), (-30, 30), (-30, 30)),
    "Shoulder": ((-180, 180), (-180, 180), (-180, 180)),
    # Elbow flexion: about z, forearm folding forward (left: -z, right: +z).
    "L_Elbow": ((-20, 20), (-150, 20), (-180, 5)),
    "R_Elbow": ((-20, 20), (-150, 20), (-5, 180)),
    "Wrist": ((-90, 90), (-90, 90), (-90, 90)),
    "Hand": ((-90, 90), (-90, 90), (-90, 90)),
}


@dataclass(frozen=True)
class Skeleton:
    names: tuple[str, ...]
    parents: np.ndarray  # [24] int, -1 for the root
    offsets: np.ndarray  # [24, 3] joint position in the parent's frame at rest (m)
    smpl_index: np.ndarray  # [24] the joint's index in SMPL order
    geoms: tuple[dict[str, Any], ...]  # collision shape per joint (yaml's `geom`)
    gains: np.ndarray  # [24, 2] PD (kp, kd); row 0 (root) is zero
    parts: dict[str, np.ndarray] = field(default_factory=dict)  # part -> joint indices

    @property
    def num_joints(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError as exc:
            raise KeyError(f"unknown joint {name!r}; joints are {self.names}") from exc

    def indices(self, names: list[str] | tuple[str, ...]) -> np.ndarray:
        return np.array([self.index(n) for n in names], dtype=int)

    def part_mask(self, *parts: str) -> np.ndarray:
        """[24] bool: joints in any of the named parts."""
        m = np.zeros(self.num_joints, bool)
        for p in parts:
            m[self.parts[p]] = True
        return m

    def children(self, j: int) -> list[int]:
        return [int(c) for c in np.flatnonzero(self.parents == j)]

    def descendants(self, j: int) -> list[int]:
        """All joints below j (not j itself), in depth-first order."""
        out: list[int] = []
        for c in self.children(j):
            out += [c, *self.descendants(c)]
        return out

    @cached_property
    def smpl_order(self) -> np.ndarray:
        """[24] permutation: `array_in_smpl_order[smpl_order]` gives this skeleton's order."""
        return self.smpl_index.copy()

    def limits_deg(self, j: int) -> tuple[tuple[float, float], ...]:
        """Per-hinge (x, y, z) joint limits in degrees for joint j >= 1."""
        name = self.names[j]
        if name in _LIMITS_DEG:
            return _LIMITS_DEG[name]
        return _LIMITS_DEG[name.split("_", 1)[-1]]

    def rest_positions(self) -> np.ndarray:
        """[24, 3] joint positions in the Pelvis frame at rest (T-pose)."""
        pos = np.zeros((self.num_joints, 3))
        for j in range(1, self.num_joints):
            pos[j] = pos[self.parents[j]] + self.offsets[j]
        return pos


def load_skeleton(path: str | Path = SKELETON_YAML) -> Skeleton:
    """Parse the skeleton yaml; joint order is the file's order (must be depth-first)."""
    path = Path(path)
    try:
        joints = yaml.safe_load(path.read_text())["joints"]
    except (OSError, KeyError, TypeError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: expected a yaml mapping with a 'joints' list ({exc})") from exc
    names = tuple(j["name"] for j in joints)
    parents = np.array([-1 if j["parent"] is None else names.index(j["parent"]) for j in joints])
    if parents[0] != -1 or any(parents[k] >= k for k in range(1, len(parents))):
        raise InputError(f"{path}: joints must be listed depth-first with the root first")
    offsets = np.array([j["offset"] for j in joints], dtype=float)
    gains = np.array([j.get("gains", [0.0, 0.0]) for j in joints], dtype=float)
    smpl_index = np.array([j["smpl_index"] for j in joints], dtype=int)
    lower = [n for n in names if n == "Pelvis" or n.split("_")[-1] in ("Hip", "Knee", "Ankle", "Toe")]
    left_arm = [n for n in names if n.startswith("L_") and n not in lower]
    right_arm = [n for n in names if n.startswith("R_") and n not in lower]
    upper = [n for n in names if n not in lower]
    parts = {
        "lower": np.array([names.index(n) for n in lower]),
        "upper": np.array([names.index(n) for n in upper]),
        "left_arm": np.array([names.index(n) for n in left_arm]),
        "right_arm": np.array([names.index(n) for n in right_arm]),
    }
    return Skeleton(
        names=names,
        parents=parents,
        offsets=offsets,
        smpl_index=smpl_index,
        geoms=tuple(j["geom"] for j in joints),
        gains=gains,
        parts=parts,
    )


SKELETON = load_skeleton()

# ---------------------------------------------------------------------------------------------
# Forward kinematics


def fk_numpy(root_pos: np.ndarray, local_quat: np.ndarray, skeleton: Skeleton = SKELETON) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions [T,24,3] and orientations [T,24,4] (wxyz) from root_pos [T,3], local_quat [T,24,4]."""
    root_pos = np.asarray(root_pos, float)
    local_quat = np.asarray(local_quat, float)
    T, J = local_quat.shape[:2]
    if J != skeleton.num_joints or root_pos.shape != (T, 3):
        raise ValueError(f"fk_numpy: expected root_pos [T,3] and local_quat [T,{skeleton.num_joints},4]")
    world: list[Rotation] = [None] * J  # type: ignore[list-item]
    pos = np.empty((T, J, 3))
    quat = np.empty((T, J, 4))
    for j in range(J):
        r_local = to_scipy(local_quat[:, j])
        p = skeleton.parents[j]
        if p < 0:
            world[j] = r_local
            pos[:, j] = root_pos
        else:
            world[j] = world[p] * r_local
            pos[:, j] = pos[:, p] + world[p].apply(skeleton.offsets[j])
        quat[:, j] = from_scipy(world[j])
    return pos, quat


def fk_torch(root_pos: "torch.Tensor", local_quat: "torch.Tensor", skeleton: Skeleton = SKELETON) -> tuple["torch.Tensor", "torch.Tensor"]:
    """Differentiable FK (torch + kornia): root_pos [...,3], local_quat [...,24,4] wxyz -> (pos [...,24,3], world_quat [...,24,4])."""
    import torch
    from kornia.geometry.conversions import quaternion_to_rotation_matrix, rotation_matrix_to_quaternion

    rot_local = quaternion_to_rotation_matrix(local_quat)  # [...,24,3,3]
    offsets = torch.as_tensor(skeleton.offsets, dtype=root_pos.dtype, device=root_pos.device)
    rots: list[torch.Tensor] = []
    poss: list[torch.Tensor] = []
    for j in range(skeleton.num_joints):
        p = int(skeleton.parents[j])
        if p < 0:
            rots.append(rot_local[..., j, :, :])
            poss.append(root_pos)
        else:
            rots.append(rots[p] @ rot_local[..., j, :, :])
            poss.append(poss[p] + (rots[p] @ offsets[j].unsqueeze(-1)).squeeze(-1))
    rot_world = torch.stack(rots, dim=-3)
    quat_world = rotation_matrix_to_quaternion(rot_world)
    quat_world = torch.where(quat_world[..., :1] < 0, -quat_world, quat_world)
    return torch.stack(poss, dim=-2), quat_world


def joint_linear_velocity(joint_pos: np.ndarray, fps: float) -> np.ndarray:
    """[T,24,3] world linear velocities (m/s), central differences (one-sided at the ends)."""
    joint_pos = np.asarray(joint_pos, float)
    if joint_pos.shape[0] < 2:
        return np.zeros_like(joint_pos)
    return np.gradient(joint_pos, 1.0 / fps, axis=0)


def joint_angular_velocity(world_quat: np.ndarray, fps: float) -> np.ndarray:
    """[T,J,3] world angular velocities (rad/s) from world orientations [T,J,4]; forward differences, last repeated."""
    world_quat = np.asarray(world_quat, float)
    T, J = world_quat.shape[:2]
    out = np.zeros((T, J, 3))
    if T < 2:
        return out
    r0 = to_scipy(world_quat[:-1])
    r1 = to_scipy(world_quat[1:])
    out[:-1] = ((r1 * r0.inv()).as_rotvec() * fps).reshape(T - 1, J, 3)
    out[-1] = out[-2]
    return out


# ---------------------------------------------------------------------------------------------
# Poses


def geom_volume(geom: dict) -> float:
    """Volume (m^3) of one yaml collision shape."""
    if "sphere" in geom:
        return 4.0 / 3.0 * np.pi * geom["sphere"] ** 3
    if "capsule" in geom:
        a = np.array(geom["capsule"][:3])
        b = np.array(geom["capsule"][3:])
        r = geom["r"]
        return float(np.pi * r * r * np.linalg.norm(b - a) + 4.0 / 3.0 * np.pi * r**3)
    if "box" in geom:
        return float(8.0 * np.prod(geom["box"]["size"]))
    raise ValueError(f"unknown geom {geom}")


def geom_centre(geom: dict) -> np.ndarray:
    """[3] centroid of one yaml collision shape in its body's frame."""
    if "capsule" in geom:
        return 0.5 * (np.array(geom["capsule"][:3], float) + np.array(geom["capsule"][3:], float))
    if "box" in geom:
        return np.array(geom["box"]["pos"], float)
    return np.zeros(3)


def centre_of_mass(joint_pos: np.ndarray, joint_quat: np.ndarray, skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[T, 3] whole-body centre of mass from world joint positions [T, 24, 3] and orientations
    [T, 24, 4] (wxyz), with one density for every collision shape (as the simulated humanoid)."""
    vol = np.array([geom_volume(g) for g in skeleton.geoms])
    centre = np.stack([geom_centre(g) for g in skeleton.geoms])
    T = joint_pos.shape[0]
    world = joint_pos + to_scipy(joint_quat.reshape(-1, 4)).apply(np.tile(centre, (T, 1))).reshape(T, -1, 3)
    return np.einsum("j,tjk->tk", vol / vol.sum(), world)


def rest_local_quat(skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[24,4] identity rotations: the yaml's T-pose (arms straight out sideways)."""
    q = np.zeros((skeleton.num_joints, 4))
    q[:, 0] = 1.0
    return q


def a_pose_local_quat(arm_down_deg: float = 80.0, elbow_deg: float = 10.0, skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[24,4] a natural standing pose: arms lowered `arm_down_deg` from the T-pose, elbows slightly bent.

    The left arm points along +y at rest; lowering it is a rotation about +x by -angle (the
    right arm mirrored). A small elbow bend brings the forearms forward.
    """
    q = rest_local_quat(skeleton)
    for side, sgn in (("L", 1.0), ("R", -1.0)):
        q[skeleton.index(f"{side}_Shoulder")] = from_euler("x", [-sgn * arm_down_deg], degrees=True)
        q[skeleton.index(f"{side}_Elbow")] = from_euler("z", [-sgn * elbow_deg], degrees=True)
    return q


def body_parts(skeleton: Skeleton = SKELETON, limbs: bool = False) -> dict[str, tuple[str, ...]]:
    """Joint names of the body-part presets of docs/CONVENTIONS.md ("Body parts": masks, edits, reports):
    lower, upper, left_arm, right_arm, whole; with `limbs` also `legs` (lower without the Pelvis) and
    `head` (Neck, Head), the parts the policy corpus occludes and `pacerplus track --mask` names."""
    names = skeleton.names
    parts = {p: tuple(names[j] for j in skeleton.parts[p]) for p in PART_NAMES}
    parts["whole"] = tuple(names)
    if limbs:
        parts["legs"] = tuple(n for n in parts["lower"] if n != names[0])
        parts["head"] = ("Neck", "Head")
    return parts


def standing_root_height(local_quat: np.ndarray | None = None, skeleton: Skeleton = SKELETON, sole: float = 0.0) -> float:
    """Pelvis height (m) that puts the lowest foot geom's bottom at z = `sole` for an upright pose."""
    lq = rest_local_quat(skeleton) if local_quat is None else np.asarray(local_quat, float)
    pos, quat = fk_numpy(np.zeros((1, 3)), lq[None], skeleton)
    lowest = np.inf
    for name in ("L_Ankle", "R_Ankle", "L_Toe", "R_Toe"):
        j = skeleton.index(name)
        box = skeleton.geoms[j]["box"]
        c = np.array(box["pos"])
        h = np.array(box["size"])
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h + c
        world = pos[0, j] + to_scipy(quat[0, j]).apply(corners)
        lowest = min(lowest, float(world[:, 2].min()))
    return sole - lowest


__all__ = [
    "PART_NAMES",
    "SKELETON",
    "Skeleton",
    "a_pose_local_quat",
    "body_parts",
    "fk_numpy",
    "fk_torch",
    "joint_angular_velocity",
    "joint_linear_velocity",
    "load_skeleton",
    "rest_local_quat",
    "standing_root_height",
    "foot_box_corners",
    "foot_lowest_points",
    "FOOT_JOINT_NAMES",
]


# ---------------------------------------------------------------------------------------------
# Feet

FOOT_JOINT_NAMES = ("L_Ankle", "L_Toe", "R_Ankle", "R_Toe")


def _box_corners(j: int, skeleton: Skeleton = SKELETON) -> np.ndarray:
    box = skeleton.geoms[j]["box"]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * np.array(box["size"]) + np.array(box["pos"])


def foot_box_corners(joint_pos: np.ndarray, world_quat: np.ndarray, skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[T, 4, 8, 3] world corners of each foot body's box (L_Ankle, L_Toe, R_Ankle, R_Toe)."""
    joint_pos = np.asarray(joint_pos, float)
    out = np.empty((joint_pos.shape[0], len(FOOT_JOINT_NAMES), 8, 3))
    for f, name in enumerate(FOOT_JOINT_NAMES):
        j = skeleton.index(name)
        rot = to_scipy(world_quat[:, j])
        out[:, f] = joint_pos[:, j, None, :] + np.stack([rot.apply(c) for c in _box_corners(j, skeleton)], axis=1)
    return out


def foot_lowest_points(
    joint_pos: np.ndarray, world_quat: np.ndarray, skeleton: Skeleton = SKELETON, tol: float = 0.002
) -> np.ndarray:
    """[T, 4, 3] lowest point of each foot body's box (L_Ankle, L_Toe, R_Ankle, R_Toe) in world.

    The mean of the box corners within `tol` of the lowest one, so a flat foot gives the centre
    of its sole (stable) rather than a corner picked by rounding. Note: the evaluate stage's FS
    uses the joint xy with the rest sole offset instead (orientation ignored).
    """
    world = foot_box_corners(joint_pos, world_quat, skeleton)  # [T, 4, 8, 3]
    zmin = world[..., 2].min(axis=2, keepdims=True)
    near = (world[..., 2] <= zmin + tol)[..., None]
    return (world * near).sum(axis=2) / near.sum(axis=2)
