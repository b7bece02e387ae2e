"""Controllers as plug-ins: each a name, a frozen params dataclass (its field of
`settings.ControllerParams`, config `simulate.controller_params.<name>`; None = no parameters) and a
factory. Every controller returns whole PD targets, composed by `interface.pd_targets` (nominal
angles + its feedback, then the velocity lead of the model stepped). `searched` controllers run
inside the beam search, which adds only its sampled offsets; the others drive alone, one rollout
(runner.simulate_policy), with `pd` as the plain controller of their fall handling; a `guarded` one
drives alone too, and the search runs around it on the windows its check flags (guarded.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.simulate.controllers.pd import ReferencePD
from pacerplus.stages.simulate.controllers.speed import SpeedPD
from pacerplus.stages.simulate.interface import Controller
from pacerplus.stages.simulate.model import SimModel
from pacerplus.stages.simulate.settings import GuardedParams, PolicyParams, SimulateSettings, SpeedParams


@dataclass(frozen=True)
class ControllerPlugin:
    name: str  # the config's `simulate.controller`
    params: type | None  # its frozen params dataclass (None: no parameters)
    make: Callable[[Any, SimModel | None, HeightGrid | None, SimulateSettings], Controller]  # (params, sim, terrain, settings)
    searched: bool = True  # inside the beam search (False: drives alone, no search)
    guarded: bool = False  # drives alone; the search runs around it where a window's check fails (guarded.py)


def _pd(params: None, sim: SimModel | None, terrain: HeightGrid | None, s: SimulateSettings) -> Controller:
    return ReferencePD()


def _speed(p: SpeedParams, sim: SimModel | None, terrain: HeightGrid | None, s: SimulateSettings) -> Controller:
    return SpeedPD(float(p.scale), (float(p.from_speed), float(p.full_speed)), tuple(p.outputs), float(p.position_rate),
                   float(p.stance_ankle_position))


def _policy(p: PolicyParams, sim: SimModel | None, terrain: HeightGrid | None, s: SimulateSettings) -> Controller:
    from pacerplus.stages.simulate.policy.controller import policy_controller

    if sim is None:
        raise ValueError("controller policy needs the body model")
    return policy_controller(p.model, p.threads, sim, terrain, s.velocity_feedforward)


def _guarded(p: GuardedParams, sim: SimModel | None, terrain: HeightGrid | None, s: SimulateSettings) -> Controller:
    """The policy (controller_params.policy's model and threads); the check and search are guarded.py's."""
    return _policy(s.controller_params.policy, sim, terrain, s)


CONTROLLERS: dict[str, ControllerPlugin] = {c.name: c for c in (
    ControllerPlugin("pd", None, _pd),
    ControllerPlugin("speed", SpeedParams, _speed),
    ControllerPlugin("policy", PolicyParams, _policy, searched=False),
    ControllerPlugin("guarded", GuardedParams, _guarded, searched=False, guarded=True),
)}


def controller_params(s: SimulateSettings, name: str | None = None) -> Any:
    """The params of controller `name` (default: the configured one), None where it takes none."""
    name = name or s.controller
    return getattr(s.controller_params, name) if CONTROLLERS[name].params is not None else None


def build_controller(s: SimulateSettings, sim: SimModel | None = None, terrain: HeightGrid | None = None,
                     name: str | None = None) -> Controller:
    """Controller `name` (default: the configured one) with its params."""
    name = name or s.controller
    return CONTROLLERS[name].make(controller_params(s, name), sim, terrain, s)


__all__ = ["CONTROLLERS", "ControllerPlugin", "ReferencePD", "SpeedPD", "build_controller", "controller_params"]
