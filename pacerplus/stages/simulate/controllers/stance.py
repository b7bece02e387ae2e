"""Reference PD with the stance legs re-solved by leg IK on the simulated pose (no added force).

While the goal says a foot is planted, the PD targets of that leg (hip, knee, ankle) are not the
reference's angles but the angles that, from a *virtual pelvis*, put the simulated foot flat on
the ground where it is now:
- foot position: the simulated ankle's xy, at the reference ankle's height above the terrain;
- foot orientation: the reference foot's, turned by the heading difference between the simulated
  and the reference pelvis (heel and toe roll come from the reference);
- virtual pelvis: the simulated pelvis moved towards the reference by at most `max_shift` (height
  above the terrain, and `xy_gain` of the horizontal error) and rotated towards the reference
  orientation by at most `max_tilt`.
The PD torques then press the stance foot onto the ground without dragging it (the open-loop
reference angles disagree with where the foot really is, and the position actuators push it
along the ground), and push the pelvis towards the reference height and orientation through the
planted foot. The swing leg and the upper body keep the reference targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.motion.ik import LEGS, solve_two_bone_batch
from pacerplus.core.rotations import to_scipy, yaw_of
from pacerplus.body.skeleton import SKELETON, fk_numpy
from pacerplus.stages.simulate.interface import Goal, Observation
from pacerplus.stages.simulate.model import local_quat_from_hinges

ANKLE = {"L": SKELETON.index("L_Ankle"), "R": SKELETON.index("R_Ankle")}
HIP = {"L": SKELETON.index("L_Hip"), "R": SKELETON.index("R_Hip")}


def _hinges(joint: int) -> np.ndarray:
    return 3 * (joint - 1) + np.arange(3)


@dataclass(frozen=True)
class StanceGains:
    max_shift: float = 0.05  # m: largest virtual-pelvis shift towards the reference height / position
    xy_gain: float = 0.0  # share of the horizontal root error the virtual pelvis moves (0 = height only)
    max_tilt: float = 0.25  # rad: largest virtual-pelvis rotation towards the reference orientation
    max_dev: float = 0.6  # rad: largest change of a stance hinge target from the reference angle
    contact_on: float = 0.5  # goal foot contact above which a leg counts as stance


class StanceIK:
    """`act` as in the interface."""

    name = "stance"

    def __init__(self, gains: StanceGains | None = None):
        self.g = gains or StanceGains()

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        out = np.repeat(goal.hinge_ref[None], obs.batch, axis=0).astype(float)
        sides = [s for i, s in enumerate(("L", "R")) if goal.foot_contact[i] > self.g.contact_on]
        if not sides:
            return out
        root = obs.qpos[:, :3]
        r_pelvis = to_scipy(obs.qpos[:, 3:7])
        pos, _ = fk_numpy(root, local_quat_from_hinges(obs.qpos[:, 3:7], obs.qpos[:, 7:]))
        r_ref = to_scipy(goal.root_quat)
        yaw_diff = yaw_of(obs.qpos[:, 3:7]) - yaw_of(goal.root_quat)
        r_virtual = _towards(r_pelvis, r_ref, self.g.max_tilt)
        ground_ref = ground_at(goal, goal.root_pos[None, :2])[0]
        lift = (goal.root_pos[2] - ground_ref) - (root[:, 2] - obs.ground_z)
        shift = np.zeros_like(root)
        shift[:, 2] = lift
        shift[:, :2] = self.g.xy_gain * (goal.root_pos[None, :2] - root[:, :2])
        norm = np.linalg.norm(shift, axis=1, keepdims=True)
        p_virtual = root + shift * np.minimum(1.0, self.g.max_shift / np.maximum(norm, 1e-9))
        for side in sides:
            chain, ankle, hip = LEGS[side], ANKLE[side], HIP[side]
            ref_ankle = goal.joint_pos[ankle]
            ankle_h = ref_ankle[2] - ground_at(goal, ref_ankle[None, :2])[0]
            target = pos[:, ankle].copy()
            target[:, 2] = ground_at(goal, target[:, :2]) + ankle_h
            turn = Rotation.from_rotvec(np.outer(yaw_diff, [0.0, 0.0, 1.0]))
            r_foot = turn * to_scipy(goal.joint_rot[ankle])
            hip_pos = p_virtual + r_virtual.apply(SKELETON.offsets[hip])
            pole = (turn * to_scipy(goal.joint_rot[hip])).apply(chain.pole_axis)  # keeps the reference's thigh twist
            hip_local, knee_local, _ = solve_two_bone_batch(chain, hip_pos, r_virtual, target, pole)
            ankle_local = (r_virtual * hip_local * knee_local).inv() * r_foot
            for joint, rot in ((hip, hip_local), (chain.mid, knee_local), (ankle, ankle_local)):
                idx = _hinges(joint)
                ik = rot.as_euler("XYZ")
                ref = out[:, idx]
                dev = (ik - ref + np.pi) % (2 * np.pi) - np.pi
                out[:, idx] = ref + np.clip(dev, -self.g.max_dev, self.g.max_dev)
        return out


def ground_at(goal: Goal, xy: np.ndarray) -> np.ndarray:
    """[N] terrain height at world xy [N, 2] from the goal's heading-aligned local height map (clamped at its edge)."""
    hm = goal.height_map
    if not np.any(hm):
        return np.zeros(xy.shape[0])
    n = hm.shape[0]
    cell = goal.map_cell
    yaw = float(yaw_of(goal.root_quat))
    d = xy - goal.root_pos[None, :2]
    c, s = np.cos(yaw), np.sin(yaw)
    gx = (c * d[:, 0] + s * d[:, 1]) / cell + (n - 1) / 2
    gy = (-s * d[:, 0] + c * d[:, 1]) / cell + (n - 1) / 2
    gx, gy = np.clip(gx, 0, n - 1.001), np.clip(gy, 0, n - 1.001)
    ix, iy = gx.astype(int), gy.astype(int)
    tx, ty = gx - ix, gy - iy
    return ((1 - ty) * ((1 - tx) * hm[iy, ix] + tx * hm[iy, ix + 1]) + ty * ((1 - tx) * hm[iy + 1, ix] + tx * hm[iy + 1, ix + 1]))


def _towards(a: Rotation, b: Rotation, max_angle: float) -> Rotation:
    """Rotations from a towards b (b is one rotation) by at most max_angle."""
    delta = (b * a.inv()).as_rotvec()
    ang = np.linalg.norm(delta, axis=-1, keepdims=True)
    delta = delta * np.minimum(1.0, max_angle / np.maximum(ang, 1e-9))
    return Rotation.from_rotvec(delta) * a
