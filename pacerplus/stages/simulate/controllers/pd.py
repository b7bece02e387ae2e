"""The plainest controller: PD targets = the nominal hinge angles of the goal frame (+ the velocity lead)."""

from __future__ import annotations

import numpy as np

from pacerplus.stages.simulate.interface import Goal, Observation, pd_targets


class ReferencePD:
    name = "pd"

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        return pd_targets(obs, goal)
