"""What every stage gets: a typed context naming its inputs and where it writes.

Each stage package `pacerplus.stages.<name>` declares itself with a `StageDeclaration` named
``STAGE``; its ``run(ctx)`` reads other stages' artefacts through `ctx.path(ARTEFACT)`
(pacerplus.core.catalogue), its settings through `ctx.settings(Settings)`, and writes only under
its own `ctx.out_dir`, atomically (pacerplus.core.artefacts). The registry of stages and the
runner are one floor up, in pacerplus.pipeline.registry.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from pacerplus.core.names import path_component
from pacerplus.core.settings import from_section

if TYPE_CHECKING:
    from pacerplus.core.catalogue import Artefact

T = TypeVar("T")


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

    def path(self, artefact: "Artefact", pedestrian: str | None = None, **fields: str) -> Path:
        """Where `artefact` (pacerplus.core.catalogue) lies for this segment and `pedestrian`
        (default: this job's pedestrian, for per-pedestrian artefacts)."""
        if artefact.per_pedestrian and pedestrian is None:
            pedestrian = self.pedestrian
        return artefact.path(self.segment_dir, pedestrian if artefact.per_pedestrian else None, **fields)

    def settings(self, cls: type[T], section: str | None = None) -> T:
        """The config `section` (default: this stage's) as its typed settings dataclass."""
        name = section or self.name
        return from_section(cls, self.config.get(name, {}), name)


@dataclass(frozen=True)
class StageDeclaration:
    """What the pipeline knows of a stage; each `pacerplus.stages.<name>` package exposes one as
    ``STAGE``. Importing the package stays light: `run` and `preflight` are "module:function"
    names, imported only when the stage runs."""

    name: str
    per_pedestrian: bool  # one job per pedestrian (else one per segment)
    settings: type  # frozen dataclass of config[name]: the one source of its defaults
    reads: tuple["Artefact", ...]  # other stages' artefacts it needs (pacerplus.core.catalogue)
    writes: tuple["Artefact", ...]  # its own artefacts; the first is the job's "done" file
    run: str  # "module:function" taking a StageContext
    preflight: str | None = None  # "module:function" taking the config: refuses what the machine cannot take
    mem_mb: int = 1000  # what one job may use (the Snakemake resource; profiles may scale it)
    uses_threads: bool = False  # a job uses run.threads (or the section's own `threads`), capped to the cores
