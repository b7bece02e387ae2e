"""`pacerplus inspect LOG`: summary of a Waymo v2 log; one clear line per problem and exit 3 on a bad log."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pacerplus.pipeline.errors import EXIT_INPUT

NAME = "inspect"
HELP = "summarise a Waymo v2 log (segments, frames, cameras, LiDAR, pedestrians) and check it"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="log root folder (<root>/<component>/<segment>.parquet)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def run(args: argparse.Namespace) -> int:
    from pacerplus.pipeline.waymo.summary import format_summary, summarise_log

    summaries, problems = summarise_log(args.log)
    if args.json:
        print(json.dumps(summaries, indent=2, sort_keys=True))
    else:
        print("\n\n".join(format_summary(s) for s in summaries))
    for why in problems.values():  # segments left out: the others are still summarised
        print(f"pacerplus inspect: error: {why}", file=sys.stderr)
    return EXIT_INPUT if problems else 0
