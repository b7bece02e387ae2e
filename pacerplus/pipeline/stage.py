"""What every stage gets: a typed context naming its inputs and where it writes.

A stage module under `pacerplus.stages` exposes ``PER_PEDESTRIAN: bool`` and
``run(ctx: StageContext) -> None``. It reads other stages' artefacts through `ctx.stage_dir`,
writes only under its own `ctx.out_dir`, atomically (pacerplus.pipeline.artefacts).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import Any

from pacerplus.pipeline.errors import PacerError, UsageError
from pacerplus.pipeline.names import path_component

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


@dataclass(frozen=True)
class StageContext:
    name: str  # stage name, one of STAGES
    config: dict[str, Any]  # the merged, validated config
    log_dir: Path  # the Waymo-format log root (<root>/<component>/<segment>.parquet)
    run_dir: Path  # RUN (the --out of `pacerplus run`)
    segment: str  # segment context name, as in the log's file names
    pedestrian: str | None = None  # pedestrian id (the log's laser_object_id) for per-pedestrian stages

    @property
    def segment_dir(self) -> Path:
        """RUN/<segment folder>: the segment name encoded as a path component (pacerplus.pipeline.names)."""
        return self.run_dir / path_component(self.segment, "segment")

    def stage_dir(self, stage: str, pedestrian: str | None = None) -> Path:
        """RUN/<segment>/<stage>[/<pedestrian>]: where `stage` writes (for this pedestrian); names encoded."""
        base = self.segment_dir / stage
        return base / path_component(pedestrian, "pedestrian id") if pedestrian is not None else base

    @property
    def out_dir(self) -> Path:
        return self.stage_dir(self.name, self.pedestrian)

    @property
    def seed(self) -> int:
        return int(self.config["run"]["seed"])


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
