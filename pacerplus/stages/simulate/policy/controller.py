"""The policy behind the simulate stage's `Controller` interface: observation -> network -> PD targets.

`PolicyController(sim, terrain, lead, normalizer, net)` maps a batch of states and one goal to
ctrl = clip(nominal + net(normalize(observe(...)))). `net` is any callable on [B, OBS_DIM] float32
arrays returning [B, 69] actions (a torch module wrapped, `runtime.OnnxPolicy`, ...); with
`normalizer` None the net takes raw observations (the exported ONNX file folds the normaliser in).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.paths import resolve_shipped
from pacerplus.stages.simulate.policy.actions import action_lead, ctrl_from_action
from pacerplus.stages.simulate.policy.observations import ObsNormalizer, body_state_from_qpos, observe, reference_from_goal, terrain_ground
from pacerplus.stages.simulate.interface import Goal, Observation, pd_targets
from pacerplus.stages.simulate.model import SimModel

Net = Callable[[np.ndarray], np.ndarray]


def resolve_model(model: str) -> Path:
    """The ONNX file `model` names (relative paths: from the package's shipped files, pacerplus/)."""
    return resolve_shipped(str(model))


def policy_controller(model: str, threads: int, sim: SimModel, terrain: HeightGrid | None,
                      velocity_feedforward: bool) -> "PolicyController":
    """`controller: policy`: the ONNX policy `model` (normaliser folded in) behind the Controller interface."""
    from pacerplus.stages.simulate.policy.runtime import OnnxPolicy

    net = OnnxPolicy(resolve_model(model), int(threads))
    return PolicyController(sim, terrain, action_lead(sim, {"velocity_feedforward": velocity_feedforward}), None, net)


class PolicyController:
    name = "policy"

    def __init__(self, sim: SimModel, terrain: HeightGrid | None, lead: np.ndarray, normalizer: ObsNormalizer | None, net: Net):
        self.sim, self.lead, self.normalizer, self.net = sim, np.asarray(lead, float), normalizer, net
        self.ground = terrain_ground(terrain)
        self._data = mujoco.MjData(sim.model)

    def observation(self, obs: Observation, goal: Goal) -> np.ndarray:
        """[B, OBS_DIM] raw (unnormalised) observations."""
        body = body_state_from_qpos(self.sim, obs.qpos, obs.qvel, self._data)
        return observe(body, reference_from_goal(goal, self.lead, obs.batch), self.ground)

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        x = self.observation(obs, goal)
        x = (x if self.normalizer is None else self.normalizer.normalize(x)).astype(np.float32)
        action = np.asarray(self.net(x), float).reshape(obs.batch, -1)
        nominal = pd_targets(replace(obs, lead=self.lead), goal)  # the searched controllers' composition, no feedback
        return ctrl_from_action(action, nominal, self.sim)
