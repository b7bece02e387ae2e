"""The controller interface: what a controller sees (state + goal) and what it returns.

A controller maps a batch of humanoid states and one goal (the same 30 Hz frame for every state
of the batch) to PD targets for the 69 hinges. It never applies forces itself: the targets go to
the position actuators of the humanoid (no actuator on the root, no `xfrc_applied`). Every
controller composes its targets with `pd_targets` (nominal angles + its feedback, then the velocity
lead); the beam search only adds its sampled offsets and clips.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

N_HINGES = 69
N_JOINTS = 24


@dataclass(frozen=True)
class Observation:
    """Humanoid state of a batch of B simulations (qpos layout of docs/INTERFACES.md)."""

    qpos: np.ndarray  # [B, 76] root xyz, root quat wxyz, 69 hinge angles
    qvel: np.ndarray  # [B, 75] root linear (world), root angular (local), 69 hinge rates
    ground_z: np.ndarray  # [B] terrain height under the pelvis (m)
    lead: np.ndarray | None = None  # [69] kd / kp of the stepped model's actuators (s) with velocity feedforward, else None

    @property
    def batch(self) -> int:
        return int(self.qpos.shape[0])


@dataclass(frozen=True)
class Goal:
    """What the humanoid should do at one 30 Hz frame k."""

    frame: int  # k
    t: float  # time of the frame (s)
    root_future: np.ndarray  # [F, 3] reference root positions at t + dt_future * (1..F) (world)
    root_pos: np.ndarray  # [3] reference root position at t
    root_quat: np.ndarray  # [4] reference pelvis orientation (wxyz, world)
    root_vel: np.ndarray  # [3] reference root linear velocity (world, m/s)
    joint_pos: np.ndarray  # [24, 3] reference world joint positions (masked-out rows = infill prior)
    joint_rot: np.ndarray  # [24, 4] reference world joint orientations (wxyz)
    joint_vel: np.ndarray  # [24, 3] reference world joint velocities (m/s)
    hinge_ref: np.ndarray  # [69] nominal hinge angles: tracked reference where mask = 1, infill prior where 0
    hinge_vel: np.ndarray  # [69] nominal hinge rates (rad/s)
    mask: np.ndarray  # [24] bool, 1 = tracked joint (reference trusted), 0 = infilled
    height_map: np.ndarray  # [H, W] terrain heights around the reference root, heading-aligned grid (m)
    foot_contact: np.ndarray  # [2] reference left / right foot in contact (0..1)
    map_cell: float = 0.1  # cell size of height_map (m)
    com: np.ndarray | None = None  # [3] reference whole-body centre of mass (world; None: not known)


class Controller(Protocol):
    """Maps states + goal to PD targets (rad) for the 69 hinges: [B, 69]."""

    name: str

    def act(self, obs: Observation, goal: Goal) -> np.ndarray: ...


def pd_targets(obs: Observation, goal: Goal, feedback: np.ndarray | None = None) -> np.ndarray:
    """[B, 69] PD targets: (the goal's nominal hinge angles + `feedback` [B, 69]) + `obs.lead` x the
    nominal hinge rates, in that order. With the lead the actuator force is kp (q_ref - q) +
    kd (qdot_ref - qdot), a PD around the reference rate instead of around rest."""
    ctrl = np.repeat(goal.hinge_ref[None], obs.batch, axis=0).astype(float)
    if feedback is not None:
        ctrl = ctrl + feedback
    if obs.lead is not None:
        ctrl += obs.lead * goal.hinge_vel
    return ctrl
