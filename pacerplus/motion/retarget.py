"""Retarget world-frame joint rotations of another skeleton onto the 24-joint skeleton.

A source joint's world rotation G_src(t) (already in our world axes) turns the source's rest
bone direction d_src into its current direction. We give our joint the world rotation
G(t) = G_src(t) * A, where A turns our rest bone direction into d_src, so our bone points where
the source bone points even when the two rest poses differ (T-pose vs arms down). Joints
without a source keep their parent's world rotation (identity local rotation).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.rotations import from_scipy
from pacerplus.body.skeleton import SKELETON

# the child whose bone defines each joint's direction (leaves: their own offset)
_MAIN_CHILD = {
    "Pelvis": "Torso", "Torso": "Spine", "Spine": "Chest", "Chest": "Neck", "Neck": "Head",
    "L_Hip": "L_Knee", "L_Knee": "L_Ankle", "L_Ankle": "L_Toe",
    "R_Hip": "R_Knee", "R_Knee": "R_Ankle", "R_Ankle": "R_Toe",
    "L_Thorax": "L_Shoulder", "L_Shoulder": "L_Elbow", "L_Elbow": "L_Wrist", "L_Wrist": "L_Hand",
    "R_Thorax": "R_Shoulder", "R_Shoulder": "R_Elbow", "R_Elbow": "R_Wrist", "R_Wrist": "R_Hand",
}


def our_bone_direction(j: int) -> np.ndarray:
    """Unit rest direction of joint j's bone (towards its main child; leaves continue their parent bone)."""
    name = SKELETON.names[j]
    child = _MAIN_CHILD.get(name)
    if child is not None:
        d = SKELETON.rest_positions()[SKELETON.index(child)] - SKELETON.rest_positions()[j]
    else:
        d = SKELETON.offsets[j]
    return d / np.linalg.norm(d)


def our_pelvis_axes() -> tuple[np.ndarray, np.ndarray]:
    """Rest (up, left) of the pelvis: towards the Torso, and from R_Hip to L_Hip."""
    rest = SKELETON.rest_positions()
    up = rest[SKELETON.index("Torso")]
    left = rest[SKELETON.index("L_Hip")] - rest[SKELETON.index("R_Hip")]
    return up / np.linalg.norm(up), left / np.linalg.norm(left)


def rest_alignment(ours: np.ndarray, src: np.ndarray) -> Rotation:
    """The smallest rotation taking our rest direction onto the source's."""
    if np.linalg.norm(np.cross(ours, src)) < 1e-9 and ours @ src > 0:
        return Rotation.identity()
    rot, _ = Rotation.align_vectors(src[None], ours[None])
    return rot


def pelvis_alignment(src_up: np.ndarray, src_left: np.ndarray) -> Rotation:
    up, left = our_pelvis_axes()
    rot, _ = Rotation.align_vectors(np.stack([src_up, src_left]), np.stack([up, left]), weights=[np.inf, 1.0])
    return rot


def retarget(
    world_rot: dict[int, Rotation],
    src_dir: dict[int, np.ndarray | None],
    pelvis_axes: tuple[np.ndarray, np.ndarray] | None,
    num_frames: int,
) -> np.ndarray:
    """[T,24,4] local rotations from source world rotations (our world axes) of the mapped joints.

    `src_dir[j]` is the source rest bone direction for our joint j (None: no alignment);
    `pelvis_axes` the source rest (up, left) of the pelvis (None: identity alignment).
    """
    world: list[Rotation] = []
    local = np.empty((num_frames, SKELETON.num_joints, 4))
    ident = Rotation.from_quat(np.tile([0.0, 0.0, 0.0, 1.0], (num_frames, 1)))
    for j in range(SKELETON.num_joints):
        p = SKELETON.parents[j]
        if j in world_rot:
            if j == 0:
                A = pelvis_alignment(*pelvis_axes) if pelvis_axes is not None else Rotation.identity()
            else:
                d = src_dir.get(j)
                A = rest_alignment(our_bone_direction(j), d / np.linalg.norm(d)) if d is not None else Rotation.identity()
            g = world_rot[j] * A
        else:
            g = world[p] if p >= 0 else ident
        world.append(g)
        local[:, j] = from_scipy(g if p < 0 else world[p].inv() * g, (num_frames,))
    return local


def distribute(local_quat: np.ndarray, joints: list[str]) -> np.ndarray:
    """Spread the first joint's local rotation evenly over a parent->child chain of joints (same total)."""
    out = np.array(local_quat, float)
    idx = SKELETON.indices(joints)
    rv = Rotation.from_quat(out[:, idx[0]][:, [1, 2, 3, 0]]).as_rotvec() / len(idx)
    part = from_scipy(Rotation.from_rotvec(rv))
    for j in idx:
        out[:, j] = part
    return out


def project_to_hinge(local_quat: np.ndarray, joints: list[str], axis: tuple[float, float, float]) -> np.ndarray:
    """Keep only the twist about `axis` of the named joints' local rotations (swing-twist split).

    For joints that are 1-DoF hinges in the source (DeepMimic knees and elbows): rest-pose
    alignment otherwise leaks a little of a large flexion into the other two axes.
    """
    out = np.array(local_quat, float)
    n = np.asarray(axis, float) / np.linalg.norm(axis)
    for j in SKELETON.indices(joints):
        q = out[:, j]
        twist = np.concatenate([q[:, :1], (q[:, 1:] @ n)[:, None] * n[None]], axis=1)
        norm = np.linalg.norm(twist, axis=1, keepdims=True)
        twist = np.where(norm > 1e-12, twist / np.maximum(norm, 1e-12), np.array([1.0, 0, 0, 0]))
        out[:, j] = twist * np.where(twist[:, :1] < 0, -1.0, 1.0)
    return out
