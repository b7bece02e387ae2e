"""30 Hz recording of a simulated path: qpos, world joint positions, foot contacts, torques."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.stages.simulate.model import SimModel


@dataclass(frozen=True)
class Recording:
    qpos: np.ndarray  # [T, 76]
    joint_pos: np.ndarray  # [T, 24, 3] world body origins
    foot_contact: np.ndarray  # [T, 4] bool: L_Ankle, L_Toe, R_Ankle, R_Toe touch the ground
    torque: np.ndarray  # [T, 69] actuator torques (N m) at the frame, with the frame's PD targets
    xfrc_norm: float  # max |xfrc_applied| seen (must stay 0)


def record(sim: SimModel, states: np.ndarray, ctrl: np.ndarray) -> Recording:
    """Derived quantities of each 30 Hz state [T, nstate] under the targets [T, 69] applied from it."""
    m = sim.model
    d = mujoco.MjData(m)
    T = states.shape[0]
    qpos = np.empty((T, m.nq))
    joint_pos = np.empty((T, 24, 3))
    contact = np.zeros((T, 4), bool)
    torque = np.empty((T, m.nu))
    ground = set(sim.ground_geom_ids.tolist())
    foot_of_geom = {int(g): int(np.flatnonzero(sim.foot_body_ids == m.geom_bodyid[g])[0]) for g in sim.foot_geom_ids}
    xfrc = 0.0
    for k in range(T):
        mujoco.mj_setState(m, d, states[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.ctrl[:] = ctrl[k]
        mujoco.mj_forward(m, d)
        qpos[k] = d.qpos
        joint_pos[k] = d.xpos[sim.body_ids]
        torque[k] = d.actuator_force
        xfrc = max(xfrc, float(np.abs(d.xfrc_applied).max()))
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            other = g2 if g1 in ground else g1 if g2 in ground else None
            if other in foot_of_geom:
                contact[k, foot_of_geom[other]] = True
    return Recording(qpos, joint_pos, contact, torque, xfrc)
