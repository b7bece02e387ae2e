"""The stages in order, and running one: the pipeline knows a stage only through its module."""

from __future__ import annotations

import importlib
from types import ModuleType
from typing import Any

from pacerplus.core.errors import UsageError
from pacerplus.core.stage import StageContext

STAGES: tuple[str, ...] = (
    "ingest",
    "terrain",
    "keypoints",
    "pose3d",
    "masks",
    "simulate",
    "evaluate",
    "report",
)


# Checks a stage declares to run before any job starts (module:function taking the config): they
# refuse, in one line, a config the machine cannot take (e.g. a search too large for its memory).
PREFLIGHT: dict[str, str] = {
    "simulate": "pacerplus.stages.simulate.budget:check",
}


def preflight(config: dict[str, Any], stages: tuple[str, ...] = STAGES) -> None:
    """Run the declared checks of `stages`."""
    for name in stages:
        if name in PREFLIGHT:
            module, func = PREFLIGHT[name].split(":")
            getattr(importlib.import_module(module), func)(config)


def stage_module(name: str) -> ModuleType:
    if name not in STAGES:
        raise UsageError(f"unknown stage '{name}' (stages: {', '.join(STAGES)})")
    return importlib.import_module(f"pacerplus.stages.{name}")


def run_stage(ctx: StageContext) -> None:
    mod = stage_module(ctx.name)
    if getattr(mod, "PER_PEDESTRIAN", False) and ctx.pedestrian is None:
        raise UsageError(f"stage '{ctx.name}' runs per pedestrian: give --pedestrian")
    preflight(ctx.config, (ctx.name,))
    out = ctx.out_dir
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp"):  # left by a killed job (artefacts are written to .NAME.tmp, then renamed)
        stale.unlink(missing_ok=True)
    mod.run(ctx)
