"""`pacerplus inspect LOG [--check]`: summary of a Waymo log; one clear line per problem and exit 3 on a bad log.

LOG is a v2 log folder, or Waymo v1 input (a .tfrecord file or a folder of them), which is
converted to v2 in a temporary folder first (pacerplus.io.waymo_v1.detect.v2_view) and then
summarised exactly like a v2 log.

`--check` also validates the values `run` relies on (pacerplus.io.waymo.check) and prints
the counts per problem and segment: exit 3 when an error-level problem is found, 0 with warnings.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pacerplus.core.errors import EXIT_INPUT

NAME = "inspect"
HELP = "summarise a Waymo log (v2 folder or v1 .tfrecord: segments, frames, cameras, LiDAR, pedestrians) and check it"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="log root folder (<root>/<component>/<segment>.parquet), or a Waymo v1 "
                                         ".tfrecord file or folder of them")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--check", action="store_true",
                   help="also check the values run relies on: every image decodes cleanly at the calibrated size, "
                        "boxes are finite and plausible (ingest limits), timestamps are frames and in order")
    p.add_argument("--config", type=Path, default=None, help="user config whose ingest limits --check applies")


def run(args: argparse.Namespace) -> int:
    from pacerplus.io.waymo_v1.detect import is_v1, v2_view

    if is_v1(args.log):
        print(f"pacerplus inspect: {args.log}: read as Waymo v1 TFRecord input (converted to v2 in a temporary folder)",
              file=sys.stderr)
    with v2_view(args.log) as log:
        return _inspect(args, log)


def _inspect(args: argparse.Namespace, log: Path) -> int:
    from pacerplus.io.waymo.summary import format_summary, summarise_log

    summaries, problems = summarise_log(log)
    checks = _check(args, log, summaries) if args.check else {}
    if args.json:
        from pacerplus.io.waymo.check import as_json

        if args.check:
            for s in summaries:
                s["check"] = as_json(checks[s["segment"]])
        print(json.dumps(summaries, indent=2, sort_keys=True))
    else:
        from pacerplus.io.waymo.check import format_check

        blocks = [format_summary(s) + ("\n" + format_check(s["segment"], checks[s["segment"]]) if args.check else "")
                  for s in summaries]
        print("\n\n".join(blocks))
    for why in problems.values():  # segments left out: the others are still summarised
        print(f"pacerplus inspect: error: {why}", file=sys.stderr)
    errors = {seg: [p for p in found if p.level == "error"] for seg, found in checks.items()}
    for seg, found in sorted(errors.items()):
        if found:
            kinds = ", ".join(f"{p.component} {p.kind} {p.count}" for p in found)
            print(f"pacerplus inspect: error: {args.log}: segment {seg}: --check found {kinds}", file=sys.stderr)
    return EXIT_INPUT if problems or any(errors.values()) else 0


def _check(args: argparse.Namespace, log: Path, summaries: list[dict]) -> dict:
    from pacerplus.core.config import load_config
    from pacerplus.io.waymo.check import check_values
    from pacerplus.io.waymo.plausibility import BoxLimits
    from pacerplus.io.waymo.reader import SegmentReader

    ingest = load_config(args.config)["ingest"]
    limits = BoxLimits(ingest["max_box_size"], ingest["max_box_range"], ingest["max_box_speed"])
    return {s["segment"]: check_values(SegmentReader(log, s["segment"]), limits) for s in summaries}
