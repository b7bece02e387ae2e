"""`pacerplus stage NAME`: run one stage alone from its inputs (what each Snakemake rule calls)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.config import load_config
from pacerplus.core.names import name_of
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import STAGES, run_stage

NAME = "stage"
HELP = "run one pipeline stage alone (used by the Snakefile's rules)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("name", choices=STAGES, help="stage to run")
    p.add_argument("--log", type=Path, required=True, help="log root folder (Waymo v2 layout)")
    p.add_argument("--run", type=Path, required=True, help="run folder (RUN)")
    p.add_argument("--segment", required=True,
                   help="segment folder name under RUN: the segment name, encoded as in docs/CLI.md (ordinary names as they are)")
    p.add_argument("--pedestrian", default=None,
                   help="pedestrian folder name (the pedestrian id, encoded the same way), for per-pedestrian stages")
    p.add_argument("--config", type=Path, default=None, help="user config merged over the defaults")


def run(args: argparse.Namespace) -> int:
    config = load_config(args.config)
    ctx = StageContext(
        name=args.name,
        config=config,
        log_dir=args.log,
        run_dir=args.run,
        segment=name_of(args.segment, "segment"),
        pedestrian=None if args.pedestrian is None else name_of(args.pedestrian, "pedestrian"),
    )
    run_stage(ctx)
    return 0
