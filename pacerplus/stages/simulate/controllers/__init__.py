"""Controllers behind the `Controller` interface, by the name the config uses."""

from __future__ import annotations

from pacerplus.stages.simulate.controllers.balance import BalancePD
from pacerplus.stages.simulate.controllers.pd import ReferencePD

CONTROLLERS = {"pd": ReferencePD, "balance": BalancePD}

__all__ = ["CONTROLLERS", "BalancePD", "ReferencePD"]
