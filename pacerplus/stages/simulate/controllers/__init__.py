"""Controllers behind the `Controller` interface, by the name the config uses."""

from __future__ import annotations

from pacerplus.stages.simulate.controllers.balance import BalancePD, SpeedPD
from pacerplus.stages.simulate.controllers.pd import ReferencePD
from pacerplus.stages.simulate.controllers.stance import StanceIK

CONTROLLERS = {"pd": ReferencePD, "balance": BalancePD, "speed": SpeedPD, "stance": StanceIK}

__all__ = ["CONTROLLERS", "BalancePD", "ReferencePD", "SpeedPD", "StanceIK"]
