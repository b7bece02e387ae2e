"""`pacerplus run LOG --out RUN`: the whole pipeline with Snakemake; ends with the main table and report path.

LOG is a v2 log folder, or Waymo v1 input (a .tfrecord file or a folder of them): that is first
converted into RUN/_v2_log/ (once: a rerun with the same input files converts nothing; see
pacerplus.io.waymo_v1.detect.cached_v2_log), which the pipeline then reads as any v2 log.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.catalogue import EVAL_TABLE_MD, REPORT
from pacerplus.pipeline.damage import segment_damage
from pacerplus.core.names import path_component
from pacerplus.pipeline.registry import STAGES

NAME = "run"
HELP = "run the pipeline (ingest -> ... -> report) on a log with Snakemake"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, help="log root folder (Waymo v2 layout <root>/<component>/<segment>.parquet), "
                                         "or a Waymo v1 .tfrecord file or folder of them (converted into RUN/_v2_log)")
    p.add_argument("--out", type=Path, required=True, help="run folder RUN (artefacts under RUN/<segment>/<stage>/)")
    p.add_argument("--cores", type=int, default=2, help="CPU cores Snakemake may use (jobs run in parallel)")
    p.add_argument("--config", type=Path, default=None, help="user config merged over the shipped default (`pacerplus config show`)")
    p.add_argument("--until", choices=STAGES, default=None, help="stop after this stage (default: the last stage available)")
    p.add_argument("--pedestrians", default="", help="comma-separated pedestrian ids to run (default: all)")
    p.add_argument("--dry-run", action="store_true", help="show what would run, run nothing")
    p.add_argument("--force", choices=STAGES, default=None, help="rerun this stage (and what depends on it) even if up to date")
    p.add_argument("--profile", default="local", help="Snakemake profile: a shipped one (local, slurm, kubernetes: `pacerplus config path profiles/NAME`) or a folder")
    p.add_argument("--executor", default=None, help="override the profile's Snakemake executor (e.g. local, slurm)")


def run(args: argparse.Namespace) -> int:
    from pacerplus.pipeline.snakemake_driver import Progress, RunOptions, run_workflow

    opts = RunOptions(
        log=_v2_log(args.log, args.out), out=args.out, cores=args.cores, config_file=args.config, until=args.until,
        pedestrians=tuple(p for p in args.pedestrians.split(",") if p), dry_run=args.dry_run,
        force=args.force, profile=args.profile, executor=args.executor,
    )
    progress = Progress()
    console = progress.console
    result = run_workflow(opts, progress, on_pass=lambda n: console.print(
        f"pass {n}: jobs failed; running what does not depend on them", highlight=False))
    if args.dry_run and result.job_stats:
        console.print("would run (jobs after the ingest checkpoint are planned once it has run):", highlight=False)
        console.print("\n".join(result.job_stats), highlight=False, markup=False)
    if result.unknown_pedestrians:
        console.print(f"pacerplus run: error: pedestrian(s) {', '.join(result.unknown_pedestrians)} "
                      f"not found in any segment of {args.log}", highlight=False)
    for line in result.refused:
        console.print(f"pacerplus run: error: {line}", highlight=False, markup=False)
    if result.failures:
        console.print(f"\n{len(result.failures)} job(s) failed:", highlight=False)
        for f in result.failures:
            console.print(f"  {f.describe()}", highlight=False, markup=False)
            if f.log is not None:
                console.print(f"    log: {f.log}", highlight=False, markup=False)
    elif result.returncode != 0:
        console.print(f"pacerplus run: error: Snakemake exited with {result.returncode} "
                      f"(see {args.out / 'logs' / 'snakemake.log'})", highlight=False, markup=False)
    if not args.dry_run:
        _print_outputs(args.out, result.segments)
    return 0 if result.ok else 1


def _v2_log(log: Path, run_dir: Path) -> Path:
    """The v2 log the pipeline reads: LOG itself, or for v1 input its conversion in RUN/_v2_log/
    (made under the run folder's lock, so two runs never convert into one folder at once)."""
    from pacerplus.io.waymo_v1.detect import V2_CACHE, cached_v2_log, is_v1
    from pacerplus.pipeline.run_process import RunFolderLock, folder_problem

    if not is_v1(log):
        return log
    cache = run_dir / V2_CACHE

    def said(done: object) -> None:
        line = f"{done}: up to date in {cache}" if isinstance(done, str) else f"converted {done.line()}"
        print(f"v1 input: {line}", flush=True)

    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise folder_problem(exc, run_dir) from None
    with RunFolderLock(run_dir.resolve()):
        return cached_v2_log(log, cache, on_segment=said)


def _print_outputs(run_dir: Path, segments: list[str]) -> None:
    for name in segments:
        seg = path_component(name)
        table = EVAL_TABLE_MD.path(run_dir / seg)
        if table.exists():
            print(f"\n{table}:\n")
            print(table.read_text())
        report = REPORT.path(run_dir / seg)
        if report.exists():
            print(f"report: {report.resolve()}")
        damage = segment_damage(run_dir / seg)
        if damage:
            print(damage)
        elif not table.exists() and (run_dir / seg).is_dir():
            print(f"{name}: artefacts under {(run_dir / seg).resolve()}")
        elif not table.exists():
            print(f"{name}: no artefacts written (see the errors above)")
