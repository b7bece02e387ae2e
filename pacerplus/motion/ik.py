"""Analytic two-bone inverse kinematics (hip-knee-ankle, shoulder-elbow-wrist) on scipy rotations.

The middle joint bends about one local hinge axis; the first joint's rotation comes from
`Rotation.align_vectors` with the limb direction aligned exactly (infinite weight) and the middle
joint pointed towards a pole direction (knee forward, elbow down/out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.body.skeleton import SKELETON


@dataclass(frozen=True)
class TwoBoneChain:
    first: int  # joint index of the first joint (hip / shoulder)
    mid: int  # knee / elbow
    end: int  # ankle / wrist
    hinge_axis: tuple[float, float, float]  # mid joint's flexion axis (its local frame)
    flex_sign: float  # +1 if flexion is a positive rotation about hinge_axis
    pole_axis: tuple[float, float, float]  # first joint's local direction the middle joint points to (knee: forward)

    @property
    def upper(self) -> np.ndarray:
        return SKELETON.offsets[self.mid]

    @property
    def lower(self) -> np.ndarray:
        return SKELETON.offsets[self.end]

    @property
    def max_reach(self) -> float:
        return float(np.linalg.norm(self.upper) + np.linalg.norm(self.lower))


def _chain(side: str, limb: str) -> TwoBoneChain:
    idx = SKELETON.index
    if limb == "leg":
        return TwoBoneChain(idx(f"{side}_Hip"), idx(f"{side}_Knee"), idx(f"{side}_Ankle"), (0.0, 1.0, 0.0), 1.0, (1.0, 0.0, 0.0))
    return TwoBoneChain(
        idx(f"{side}_Shoulder"), idx(f"{side}_Elbow"), idx(f"{side}_Wrist"), (0.0, 0.0, 1.0), -1.0 if side == "L" else 1.0,
        (-1.0, 0.0, 0.0),
    )


LEGS = {"L": _chain("L", "leg"), "R": _chain("R", "leg")}
ARMS = {"L": _chain("L", "arm"), "R": _chain("R", "arm")}


def flexion_for_distance(chain: TwoBoneChain, distance: float) -> float:
    """Mid-joint flexion angle (rad, signed about the hinge) giving |first -> end| = distance (clamped to reach)."""
    return float(flexion_for_distances(chain, np.array([distance]))[0])


def solve_two_bone(
    chain: TwoBoneChain,
    first_pos: np.ndarray,
    parent_rot: Rotation,
    target: np.ndarray,
    pole: np.ndarray,
    reach: float = 0.999,
) -> tuple[Rotation, Rotation, float]:
    """Local rotations (first, mid) putting the chain's end at `target` (world), middle joint towards `pole`.

    `first_pos` is the first joint's world position, `parent_rot` its parent's world rotation,
    `pole` a world direction the middle joint should point to. Targets beyond `reach` x full
    length are pulled in along the limb; the middle joint never bends backwards (flexion >= 0).
    Returns (first_local, mid_local, residual distance to the target in m).
    """
    d_vec = np.asarray(target, float) - np.asarray(first_pos, float)
    dist = float(np.linalg.norm(d_vec))
    min_len = abs(np.linalg.norm(chain.upper) - np.linalg.norm(chain.lower)) + 0.02
    d_use = float(np.clip(dist, min_len, reach * chain.max_reach))
    theta = flexion_for_distance(chain, d_use)
    mid_local = Rotation.from_rotvec(np.asarray(chain.hinge_axis) * theta)
    v_local = chain.upper + mid_local.apply(chain.lower)
    t_dir = d_vec / max(dist, 1e-9)
    pole = np.asarray(pole, float)
    pole_perp = pole - t_dir * (pole @ t_dir)
    # twist: the limb's own 'bend side' (knee forward / elbow back), independent of how bent it is
    axis = np.asarray(chain.pole_axis, float)
    a_perp = axis - v_local * (axis @ v_local) / (v_local @ v_local)
    if np.linalg.norm(pole_perp) < 1e-6 or np.linalg.norm(a_perp) < 1e-6:
        first_world, _ = Rotation.align_vectors(t_dir[None], v_local[None])
    else:
        first_world, _ = Rotation.align_vectors(
            np.stack([t_dir, pole_perp / np.linalg.norm(pole_perp)]),
            np.stack([v_local / np.linalg.norm(v_local), a_perp / np.linalg.norm(a_perp)]),
            weights=[np.inf, 1.0],
        )
    first_local = parent_rot.inv() * first_world
    residual = abs(dist - d_use)
    return first_local, mid_local, residual


def flexion_for_distances(chain: TwoBoneChain, distance: np.ndarray) -> np.ndarray:
    """Mid-joint flexion angles (rad, signed about the hinge) giving |first -> end| = each distance: of the two
    solutions the least flexed one that does not hyperextend; 0 (straight) beyond the unbent limb's reach."""
    a, b = chain.upper, chain.lower
    n = np.asarray(chain.hinge_axis, float)
    b_par = n * (b @ n)
    b_perp = b - b_par
    A = a @ b_perp
    B = a @ np.cross(n, b_perp)
    C = 0.5 * (np.asarray(distance, float) ** 2 - a @ a - b @ b) - a @ b_par
    c = np.clip(C / np.hypot(A, B), -1.0, 1.0)
    delta = np.arctan2(B, A)
    cand = np.stack([delta + np.arccos(c), delta - np.arccos(c)], axis=-1)
    cand = (cand + np.pi) % (2 * np.pi) - np.pi
    flex = cand * chain.flex_sign
    flex_ok = np.where(flex >= -1e-9, flex, np.inf)
    pick = np.take_along_axis(cand, np.argmin(flex_ok, axis=-1)[..., None], axis=-1)[..., 0]
    return np.where(np.isfinite(flex_ok.min(axis=-1)), pick, 0.0)


def _frame(primary: np.ndarray, secondary: np.ndarray) -> np.ndarray:
    """[T,3,3] orthonormal frames with columns (primary, secondary made orthogonal, their cross)."""
    e1 = primary / np.linalg.norm(primary, axis=-1, keepdims=True)
    s = secondary - e1 * np.sum(secondary * e1, axis=-1, keepdims=True)
    e2 = s / np.linalg.norm(s, axis=-1, keepdims=True)
    return np.stack([e1, e2, np.cross(e1, e2)], axis=-1)


def solve_two_bone_batch(
    chain: TwoBoneChain,
    first_pos: np.ndarray,
    parent_rot: Rotation,
    target: np.ndarray,
    pole: np.ndarray,
    reach: float = 0.999,
) -> tuple[Rotation, Rotation, np.ndarray]:
    """`solve_two_bone` for T frames at once (first_pos, target, pole [T,3]; parent_rot of length T).

    The first joint's world rotation is the one taking the limb's local frame (limb direction,
    bend side) onto the world frame (target direction, pole), the same alignment as
    `Rotation.align_vectors` with an infinite weight on the limb direction.
    """
    d_vec = np.asarray(target, float) - np.asarray(first_pos, float)
    dist = np.linalg.norm(d_vec, axis=-1)
    min_len = abs(np.linalg.norm(chain.upper) - np.linalg.norm(chain.lower)) + 0.02
    d_use = np.clip(dist, min_len, reach * chain.max_reach)
    theta = flexion_for_distances(chain, d_use)
    mid_local = Rotation.from_rotvec(theta[:, None] * np.asarray(chain.hinge_axis, float)[None])
    v_local = chain.upper[None] + mid_local.apply(chain.lower)
    t_dir = d_vec / np.maximum(dist, 1e-9)[:, None]
    pole = np.asarray(pole, float)
    pole_perp = pole - t_dir * np.sum(pole * t_dir, axis=-1, keepdims=True)
    fallback = np.cross(t_dir, [0.0, 1.0, 0.0])
    pole_perp = np.where((np.linalg.norm(pole_perp, axis=-1) < 1e-6)[:, None], fallback, pole_perp)
    axis = np.broadcast_to(np.asarray(chain.pole_axis, float), v_local.shape)
    world = _frame(t_dir, pole_perp)
    local = _frame(v_local, axis)
    first_world = Rotation.from_matrix(world @ np.swapaxes(local, -1, -2))
    first_local = parent_rot.inv() * first_world
    return first_local, mid_local, np.abs(dist - d_use)
