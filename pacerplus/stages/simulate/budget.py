"""The beam search's memory, estimated from the config before a job starts.

Per 0.1 s segment the search holds every sample's states and PD targets for the segment's control
steps, the rollout's per-physics-step states and sensors, and the kept beams of the whole clip.
`check(config)` refuses (EnvironmentProblem, exit 4) a `simulate` section whose estimate for a
clip of `PLANNED_SECONDS` is over half of the memory available, naming the knobs to lower.
With `controller: policy` (no search) or `guarded` (a small search) it checks instead that the policy's ONNX file exists.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import mujoco

from pacerplus.core.errors import EnvironmentProblem, InputError
from pacerplus.core.resources import available_memory, gib
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.settings import SimulateSettings

PLANNED_SECONDS = 60.0  # clip length the estimate is made for (a Waymo segment is 20 s)
SAFETY = 3.0  # temporaries (observations, costs, copies) on top of the arrays counted
BYTES = 8  # float64


@lru_cache(maxsize=1)
def _model_sizes() -> tuple[int, int, int]:
    """(full physics state size, actuators, sensors) of the humanoid on flat ground."""
    from pacerplus.stages.simulate.model import build_sim_model

    m = build_sim_model(None, 1 / 60, 1.0).model
    return mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS), m.nu, m.nsensordata


def search_bytes(s: SimulateSettings, seconds: float = PLANNED_SECONDS) -> float:
    """Estimated peak bytes of one search of these settings over `seconds` of clip."""
    nstate, nu, nsens = _model_sizes()
    substeps = max(1, round(1 / (30.0 * float(s.timestep))))
    batch = s.search.beam * s.search.samples * 2  # a backtracked segment is redone with twice the samples
    steps = s.search.segment_steps
    per_segment = batch * (steps * (nstate + nu) + substeps * (nstate + nu + nsens) + 4 * nstate)
    kept = int(seconds * 30) * s.search.beam * (nstate + nu)
    return SAFETY * BYTES * (per_segment + kept)


def check(config: dict[str, Any]) -> None:
    """Refuse a search (and each fallback) that would not fit in half the available memory."""
    from pacerplus.stages.simulate.controllers import CONTROLLERS
    from pacerplus.stages.simulate.stage import fallback_settings

    s = from_section(SimulateSettings, config["simulate"], "simulate")
    if not CONTROLLERS[s.controller].searched:  # no search: the policy's model must exist
        check_policy_model(s)
        return
    free = available_memory()
    if free is None:
        return
    for name, sec in [("simulate", s)] + [(f"simulate.fallback[{i}]", f) for i, f in enumerate(fallback_settings(s))]:
        need = search_bytes(sec)
        if need > free / 2:
            raise EnvironmentProblem(
                f"{name}.search: beam {sec.search.beam} x samples {sec.search.samples} needs ~{gib(need)} per job, more than "
                f"half of the {gib(free)} available: lower simulate.search.samples or simulate.search.beam")


def check_policy_model(s: SimulateSettings) -> None:
    """Refuse (InputError, exit 3: one line) `controller: policy` without its model file."""
    from pacerplus.stages.simulate.policy.controller import resolve_model

    path = resolve_model(s.controller_params.policy.model)
    if not path.is_file():
        raise InputError(f"simulate.controller_params.policy.model: {path}: policy model not found (controller: policy "
                         f"needs an ONNX file from `pacerplus train export`)")
