"""The policy's action: PD-target offsets around the nominal targets, for all 69 hinges.

nominal(k) = reference hinge angles at frame k (the infill prior where mask = 0) + lead * their
rates (lead = kd / kp per actuator when the simulate section's `velocity_feedforward` is on, else
0): exactly what the search's plain reference PD asks for before its feedback and sampled offsets.
ctrl = clip(nominal + action) to the actuators' ranges, as the search clips. An action of zero
is "follow the reference"; the teacher's label as an action is its feedback plus its offsets.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pacerplus.stages.simulate.model import SimModel
from pacerplus.stages.simulate.search import velocity_lead
from pacerplus.stages.simulate.target import TrackingTarget

N_ACTIONS = 69


def action_lead(sim: SimModel, section: dict[str, Any]) -> np.ndarray:
    """[69] the velocity lead (s) the simulate section's controllers add to their targets (`pd_targets`)."""
    return velocity_lead(sim.model) if section.get("velocity_feedforward", False) else np.zeros(sim.model.nu)


def nominal_ctrl(target: TrackingTarget, frames: np.ndarray, lead: np.ndarray) -> np.ndarray:
    """[B, 69] nominal PD targets at reference `frames` [B]."""
    k = np.clip(np.asarray(frames, int), 0, target.num_frames - 1)
    return target.hinge[k] + lead[None] * target.hinge_vel[k]


def action_from_ctrl(ctrl: np.ndarray, nominal: np.ndarray) -> np.ndarray:
    """[B, 69] the action that gives `ctrl` (the offset from the nominal targets)."""
    return np.asarray(ctrl, float) - nominal


def ctrl_from_action(action: np.ndarray, nominal: np.ndarray, sim: SimModel) -> np.ndarray:
    """[B, 69] PD targets: nominal + action, clipped to the actuators' control ranges (where limited)."""
    ctrl = nominal + np.asarray(action, float)
    m = sim.model
    lo, hi = m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1]
    return np.where(m.actuator_ctrllimited.astype(bool), np.clip(ctrl, lo, hi), ctrl)
