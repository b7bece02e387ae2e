"""30 Hz recording of a simulated path: qpos, world joint positions, foot contacts, torques; and the
guard on the live simulation data that no force is applied from outside the humanoid."""

from __future__ import annotations

from collections.abc import Iterable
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


def applied_force(datas: Iterable[mujoco.MjData]) -> float:
    """Largest |xfrc_applied| (N, N m) or |qfrc_applied| (N, N m) in the MjData that stepped the humanoid.

    Read on the live data right after it stepped (a state restored with mjSTATE_FULLPHYSICS carries
    neither: an MjData rebuilt from the recorded states would read 0 whatever was pushed);
    MuJoCo's apply-force helper writes into qfrc_applied, so it shows here too.
    """
    return max((max(float(np.abs(d.xfrc_applied).max(initial=0.0)), float(np.abs(d.qfrc_applied).max(initial=0.0)))
                for d in datas), default=0.0)


def check_no_applied_force(value: float) -> None:
    """Raise if `applied_force` saw anything but zero."""
    if value != 0.0:
        raise RuntimeError(f"an external force of {value:g} (xfrc_applied / qfrc_applied) was applied: not allowed")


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
    for k in range(T):
        mujoco.mj_setState(m, d, states[k], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        d.ctrl[:] = ctrl[k]
        mujoco.mj_forward(m, d)
        qpos[k] = d.qpos
        joint_pos[k] = d.xpos[sim.body_ids]
        torque[k] = d.actuator_force
        for c in d.contact[: d.ncon]:
            g1, g2 = int(c.geom1), int(c.geom2)
            other = g2 if g1 in ground else g1 if g2 in ground else None
            if other in foot_of_geom:
                contact[k, foot_of_geom[other]] = True
    return Recording(qpos, joint_pos, contact, torque)
