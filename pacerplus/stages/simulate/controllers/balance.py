"""Reference PD with balance feedback realised only through hinge targets (SIMBICON-like).

On top of the goal's nominal hinge angles:
- pelvis attitude: the pelvis tilt error (roll/pitch against the reference, in the heading frame)
  and its rate are fed back into the hip targets of the stance leg(s), so the legs hold the
  pelvis upright the way a stance hip does (no torque on the pelvis itself);
- foot placement: the root's horizontal position and velocity error (heading frame) shift the
  swing hip's pitch/roll targets (step further when ahead / too fast, as in SIMBICON's
  d and v feedback), and the stance ankle's targets by a smaller amount (ankle strategy).
Stance / swing comes from the goal's reference foot contacts.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.pipeline.skeleton import SKELETON
from pacerplus.stages.simulate.interface import Goal, Observation


def _hinge(joint: str, axis: int) -> int:
    return 3 * (SKELETON.index(joint) - 1) + axis


@dataclass(frozen=True)
class BalanceGains:
    tilt_p: float = 0.6  # stance-hip target change per rad of pelvis tilt error
    tilt_d: float = 0.05  # ... per rad/s of pelvis tilt rate
    place_d: float = 0.4  # swing-hip target per m of root position error (heading frame)
    place_v: float = 0.2  # swing-hip target per m/s of root velocity error
    ankle: float = 0.3  # stance-ankle target per m of root position error
    limit: float = 0.5  # clip of every feedback term (rad)


class BalancePD:
    name = "balance"

    def __init__(self, gains: BalanceGains | None = None):
        self.g = gains or BalanceGains()

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        g = self.g
        B = obs.batch
        out = np.repeat(goal.hinge_ref[None], B, axis=0).astype(float)
        yaw = _yaw(goal.root_quat[None])[0]
        c, s = np.cos(yaw), np.sin(yaw)
        # pelvis tilt error in the heading frame: world up axis of the pelvis vs the reference
        up = _up(obs.qpos[:, 3:7])
        up_ref = _up(goal.root_quat[None])[0]
        d_up = up - up_ref[None]
        fwd_tilt = c * d_up[:, 0] + s * d_up[:, 1]  # >0: pelvis top leans forward
        side_tilt = -s * d_up[:, 0] + c * d_up[:, 1]  # >0: leans left
        w_world = obs.qvel[:, 3:6]  # free joint angular velocity, local frame
        # position / velocity error of the root in the heading frame
        dp = obs.qpos[:, :2] - goal.root_pos[None, :2]
        dv = obs.qvel[:, :2] - goal.root_vel[None, :2]
        ex, ey = c * dp[:, 0] + s * dp[:, 1], -s * dp[:, 0] + c * dp[:, 1]
        evx, evy = c * dv[:, 0] + s * dv[:, 1], -s * dv[:, 0] + c * dv[:, 1]
        contact = np.clip(goal.foot_contact, 0.0, 1.0)
        for side, stance in (("L", contact[0]), ("R", contact[1])):
            swing = 1.0 - stance
            hip_y, hip_x = _hinge(f"{side}_Hip", 1), _hinge(f"{side}_Hip", 0)
            ank_y, ank_x = _hinge(f"{side}_Ankle", 1), _hinge(f"{side}_Ankle", 0)
            # stance hip: rotate the pelvis back upright (hip pitch about +y tilts the pelvis forward)
            pitch_fb = np.clip(g.tilt_p * fwd_tilt + g.tilt_d * w_world[:, 1], -g.limit, g.limit)
            roll_fb = np.clip(g.tilt_p * side_tilt - g.tilt_d * w_world[:, 0], -g.limit, g.limit)
            out[:, hip_y] += stance * pitch_fb
            out[:, hip_x] -= stance * roll_fb
            # swing hip: place the foot where the body is going (flexion = -y)
            place_x = np.clip(g.place_d * ex + g.place_v * evx, -g.limit, g.limit)
            place_y = np.clip(g.place_d * ey + g.place_v * evy, -g.limit, g.limit)
            out[:, hip_y] -= swing * place_x
            out[:, hip_x] -= swing * place_y
            # stance ankle: push the centre of pressure towards the error
            out[:, ank_y] -= stance * np.clip(g.ankle * ex, -g.limit, g.limit)
            out[:, ank_x] += stance * np.clip(g.ankle * ey, -g.limit, g.limit)
        return out


def _up(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    return np.stack([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)], axis=-1)


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat[:, 0], quat[:, 1], quat[:, 2], quat[:, 3]
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
