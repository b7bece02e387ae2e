"""Controllers behind the `Controller` interface, by the name the config uses."""

from __future__ import annotations

from typing import Any

from pacerplus.stages.simulate.controllers.balance import BalancePD, SpeedPD
from pacerplus.stages.simulate.controllers.pd import ReferencePD
from pacerplus.stages.simulate.controllers.stance import StanceIK
from pacerplus.stages.simulate.interface import Controller

CONTROLLERS = {"pd": ReferencePD, "balance": BalancePD, "speed": SpeedPD, "stance": StanceIK}


def build_controller(section: dict[str, Any]) -> Controller:
    """The controller a `simulate` config section names, with its settings."""
    name = section["controller"]
    if name == "policy":  # the learned tracker drives (runner.simulate_policy); the plain PD is what its fall handling runs
        return ReferencePD()
    if name == "speed" and section.get("speed_feedback"):
        fb = section["speed_feedback"]
        return SpeedPD(float(fb["scale"]), (float(fb["from_speed"]), float(fb["full_speed"])), tuple(fb["outputs"]),
                       float(fb.get("position_rate", 0.0)), float(fb.get("stance_ankle_position", 0.0)))
    return CONTROLLERS[name]()


__all__ = ["CONTROLLERS", "BalancePD", "ReferencePD", "SpeedPD", "StanceIK", "build_controller"]
