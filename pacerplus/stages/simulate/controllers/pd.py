"""The plainest controller: PD targets = the nominal hinge angles of the goal frame."""

from __future__ import annotations

import numpy as np

from pacerplus.stages.simulate.interface import Goal, Observation


class ReferencePD:
    name = "pd"

    def act(self, obs: Observation, goal: Goal) -> np.ndarray:
        return np.repeat(goal.hinge_ref[None], obs.batch, axis=0).astype(float)
