"""The stages in order, and running one: the pipeline knows a stage only through its declaration
(`STAGE` in `pacerplus.stages.<name>`, a pacerplus.core.stage.StageDeclaration)."""

from __future__ import annotations

import importlib
from functools import cache
from typing import Any, Callable

from pacerplus.core.errors import UsageError
from pacerplus.core.stage import StageContext, StageDeclaration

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


def _resolve(target: str) -> Callable[..., Any]:
    module, func = target.split(":")
    return getattr(importlib.import_module(module), func)


@cache
def declaration(name: str) -> StageDeclaration:
    """The declaration of stage `name` (imports only the stage package, which stays light)."""
    if name not in STAGES:
        raise UsageError(f"unknown stage '{name}' (stages: {', '.join(STAGES)})")
    return importlib.import_module(f"pacerplus.stages.{name}").STAGE


def preflight(config: dict[str, Any], stages: tuple[str, ...] = STAGES) -> None:
    """Run the declared up-front checks of `stages`: each refuses, in one line, a config the
    machine cannot take (e.g. a search too large for its memory)."""
    for name in stages:
        check = declaration(name).preflight
        if check:
            _resolve(check)(config)


def run_stage(ctx: StageContext) -> None:
    decl = declaration(ctx.name)
    if decl.per_pedestrian and ctx.pedestrian is None:
        raise UsageError(f"stage '{ctx.name}' runs per pedestrian: give --pedestrian")
    preflight(ctx.config, (ctx.name,))
    out = ctx.out_dir
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob(".*.tmp"):  # left by a killed job (artefacts are written to .NAME.tmp, then renamed)
        stale.unlink(missing_ok=True)
    _resolve(decl.run)(ctx)
