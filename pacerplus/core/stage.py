"""What every stage gets: a typed context naming its inputs and where it writes.

A stage module under `pacerplus.stages` exposes ``PER_PEDESTRIAN: bool`` and
``run(ctx: StageContext) -> None``. It reads other stages' artefacts through `ctx.stage_dir`,
writes only under its own `ctx.out_dir`, atomically (pacerplus.core.artefacts). The registry of
stages and the runner are one floor up, in pacerplus.pipeline.registry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pacerplus.core.names import path_component


@dataclass(frozen=True)
class StageContext:
    name: str  # stage name, one of pacerplus.pipeline.registry.STAGES
    config: dict[str, Any]  # the merged, validated config
    log_dir: Path  # the Waymo-format log root (<root>/<component>/<segment>.parquet)
    run_dir: Path  # RUN (the --out of `pacerplus run`)
    segment: str  # segment context name, as in the log's file names
    pedestrian: str | None = None  # pedestrian id (the log's laser_object_id) for per-pedestrian stages

    @property
    def segment_dir(self) -> Path:
        """RUN/<segment folder>: the segment name encoded as a path component (pacerplus.core.names)."""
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
