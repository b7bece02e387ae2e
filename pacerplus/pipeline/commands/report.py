"""`pacerplus report RUN_DIR`: print a run's main tables (from every segment's evaluate/metrics.parquet).

With several segments it also writes the run-level summary RUN/summary/table.{md,csv,tex}.
`--rerun FILE.rrd [--log LOG]` also exports the run for 3D inspection (needs rerun-sdk).
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from pacerplus.core.artefacts import read_parquet, write_bytes
from pacerplus.core.catalogue import EVAL_TABLE_CSV, EVAL_TABLE_MD, EVAL_TABLE_TEX, METRICS
from pacerplus.core.errors import InputError

NAME = "report"
HELP = "print a run's evaluation tables (and write a run-level summary for several segments)"
ROWS = ("kinematic", "interpolated", "physics_full", "physics_masked")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="run folder (the --out of `pacerplus run`)")
    p.add_argument("--format", choices=("text", "md", "csv", "tex"), default="text", help="how to print the tables")
    p.add_argument("--split", action="store_true", help="also print the tracked vs infilled table")
    p.add_argument("--rerun", type=Path, default=None, metavar="RRD",
                   help="also export the run (terrain, LiDAR, boxes, skeletons) as a rerun recording (an .rrd file)")
    p.add_argument("--log", type=Path, default=None, help="the run's log folder (LiDAR and ground truth for --rerun)")


def run_records(run_dir: Path) -> tuple[list[dict[str, Any]], list[str]]:
    """Every segment's per-pedestrian records, and the segments they came from."""
    if not run_dir.is_dir():
        raise InputError(f"{run_dir}: run folder not found")
    paths = sorted(run_dir.glob(f"*/{METRICS.stage}/{METRICS.name}"))
    if not paths:
        raise InputError(f"{run_dir}: no <segment>/{METRICS.stage}/{METRICS.name} (run the evaluate stage first)")
    records: list[dict[str, Any]] = []
    for path in paths:
        records += read_parquet(path).to_pylist()
    return records, [p.parent.parent.name for p in paths]


def run(args: argparse.Namespace) -> int:
    from pacerplus.stages.evaluate import tables as T  # the table code lives with the stage

    records, segments = run_records(args.run_dir)
    shown = T.build_tables(records, T.table_rows(records, ROWS))
    title = f"pacerplus evaluation: run {args.run_dir.name} ({', '.join(segments)})"
    if len(segments) > 1:
        out = args.run_dir / "summary"
        write_bytes(out / EVAL_TABLE_MD.name, T.to_markdown(shown, title).encode())
        write_bytes(out / EVAL_TABLE_CSV.name, T.to_csv(shown).encode())
        write_bytes(out / EVAL_TABLE_TEX.name, T.to_latex(shown).encode())
    printed = shown if args.split else [t for t in shown if t.name == "main"]
    text = {
        "text": lambda: T.to_terminal(printed),
        "md": lambda: T.to_markdown(printed, title),
        "csv": lambda: T.to_csv(printed),
        "tex": lambda: T.to_latex(printed),
    }[args.format]()
    print(text)
    if args.rerun is not None:
        from pacerplus.stages.report.rerun_export import export_rerun

        counts = export_rerun(args.run_dir, args.log, args.rerun)
        print(f"rerun recording written to {args.rerun}: {counts['pedestrians']} pedestrian(s), "
              f"{counts['lidar_frames']} LiDAR frame(s), {counts['segments']} segment(s)")
    if len(segments) > 1:
        print(f"run-level summary of {len(segments)} segments written to {args.run_dir / 'summary'}/table.{{md,csv,tex}}")
    return 0
