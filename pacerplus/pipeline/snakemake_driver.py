"""Run the pacerplus Snakefile with Snakemake's CLI (the venv's `python -m snakemake`), showing progress.

`run_workflow(options)` checks the log and config, clears a stale lock left by a killed run,
starts Snakemake with ``--keep-going --rerun-incomplete`` under an executor profile
(the shipped pacerplus/configs/profiles/<name>) and the pacerplus logger plug-in (snakemake_logger_plugin_pacerplus:
one JSON line per Snakemake event), follows those events to show which stage/pedestrian runs and
an ETA (pacerplus.pipeline.eta: measured CPU cost per stage and pedestrian-second), and collects the failed jobs with the one-line error from each job's log. When per-pedestrian
jobs failed and the run goes on to evaluate/report, a second pass runs those segment-level
stages on the pedestrians that did finish. Snakemake itself decides what is up to date, so a
rerun with nothing changed runs nothing and a killed run resumes.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from pacerplus.core.artefacts import write_bytes
from pacerplus.core.catalogue import SEGMENT, read_segment
from pacerplus.core.config import load_config
from pacerplus.core.errors import UsageError
from pacerplus.core.paths import PROFILES_DIR, SNAKEFILE
from pacerplus.pipeline.eta import (SEGMENT_SECONDS, eta_seconds, format_seconds, job_cost, observed_speed,
                                    pedestrian_seconds)
from pacerplus.pipeline.run_process import WRITE_ERRNOS, Interrupted, ProcessTree, RunFolderLock, folder_problem
from pacerplus.pipeline.registry import STAGES, preflight
from pacerplus.core.names import path_component
from pacerplus.io.waymo.reader import scan_segments
from pacerplus.core.resources import headless_gl

AGGREGATE_STAGES = ("evaluate", "report")  # per-segment stages over all pedestrians


@dataclass(frozen=True)
class RunOptions:
    log: Path
    out: Path
    cores: int = 2
    config_file: Path | None = None
    until: str | None = None
    pedestrians: tuple[str, ...] = ()
    dry_run: bool = False
    force: str | None = None
    profile: str = "local"
    executor: str | None = None
    extra_args: tuple[str, ...] = ()


@dataclass
class JobFailure:
    rule: str
    wildcards: dict[str, str]
    log: Path | None
    message: str

    @property
    def pedestrian(self) -> str | None:
        return self.wildcards.get("pedestrian")

    def describe(self) -> str:
        where = ", ".join(f"{k}={v}" for k, v in self.wildcards.items())
        return f"{self.rule} ({where}): {self.message}"


@dataclass
class RunResult:
    returncode: int
    failures: list[JobFailure] = field(default_factory=list)
    jobs_done: int = 0
    jobs_total: int = 0
    unknown_pedestrians: list[str] = field(default_factory=list)
    segments: list[str] = field(default_factory=list)  # segment names (the log's), run or attempted
    job_stats: list[str] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)  # one line per segment or pedestrian left out of the run

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.failures and not self.unknown_pedestrians and not self.refused


def profile_dir(name: str) -> Path:
    path = Path(name)
    if not path.is_dir():
        path = PROFILES_DIR / name
    if not (path / "config.yaml").exists():
        known = ", ".join(sorted(p.name for p in PROFILES_DIR.iterdir() if p.is_dir()))
        raise UsageError(f"{path}: no Snakemake profile (config.yaml) there (profiles: {known})")
    return path.resolve()


def snakemake_command(opts: RunOptions, exclude: list[str] | None = None,
                      skip_segments: list[str] | None = None) -> list[str]:
    """The Snakemake command line for these options (`exclude`: 'segment:pedestrian' pairs and
    `skip_segments`: segments to leave out)."""
    cmd = [sys.executable, "-m", "snakemake", "--snakefile", str(SNAKEFILE), "--directory", str(opts.out.resolve()),
           "--profile", str(profile_dir(opts.profile)), "--cores", str(opts.cores), "--keep-going",
           "--rerun-incomplete", "--rerun-triggers", "mtime", "params", "input", "code"]
    if opts.executor:
        cmd += ["--executor", opts.executor]
    if opts.dry_run:
        cmd.append("--dry-run")
    if opts.force:
        cmd += ["--forcerun", opts.force]
    cmd += ["--logger", "pacerplus", "--logger-pacerplus-path", str(events_path(opts.out.resolve()))]
    cmd += list(opts.extra_args)
    values = {"log": str(opts.log.resolve()), "run": str(opts.out.resolve()), "python": sys.executable}
    if opts.config_file is not None:
        values["config_file"] = str(opts.config_file.resolve())
    if opts.until:
        values["until"] = opts.until
    if opts.pedestrians:
        values["pedestrians"] = ",".join(opts.pedestrians)
    if exclude:
        values["exclude"] = ",".join(exclude)
    if skip_segments:
        values["skip_segments"] = ",".join(skip_segments)
    cmd += ["--config", *[f"{k}={v}" for k, v in values.items()]]
    return cmd


def events_path(run_dir: Path) -> Path:
    """Where the logger plug-in writes Snakemake's events for this run."""
    return run_dir / "logs" / EVENTS_LOG


# ---- following Snakemake's events ----------------------------------------------------------------
# Snakemake runs with the pacerplus logger plug-in (snakemake_logger_plugin_pacerplus), which writes
# one JSON object per log event to RUN/logs/snakemake-events.jsonl; its human-readable output still
# goes to RUN/logs/snakemake.log.

EVENTS_LOG = "snakemake-events.jsonl"
LOGGER_PLUGIN = "snakemake_logger_plugin_pacerplus"


@dataclass
class Job:
    rule: str
    jobid: str = ""
    wildcards: dict[str, str] = field(default_factory=dict)
    log: str | None = None
    started_at: float | None = None  # time.time() of its job_info event

    def label(self) -> str:
        ped = self.wildcards.get("pedestrian")
        return f"{self.rule} {ped}" if ped else self.rule

    def key(self) -> tuple[str, str | None, str | None]:
        return self.rule, self.wildcards.get("segment"), self.wildcards.get("pedestrian")


class EventFollower:
    """Snakemake's log events (the logger plug-in's JSON objects) as job starts, finishes,
    failures and step counts."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.running: dict[str, Job] = {}
        self.started: dict[str, Job] = {}
        self.finished: dict[tuple[str, str | None, str | None], float] = {}  # job key -> wall s
        self.failed: list[Job] = []
        self.done = 0
        self.total = 0
        self.job_stats: list[str] = []  # Snakemake's "Job stats" table, one line per row
        self.planned: dict[str, int] | None = None  # rule -> jobs to run, from the stats
        self.nothing_to_do = False

    def feed(self, event: dict[str, Any]) -> tuple[str | None, Job | None]:
        """Take one event; returns what happened ('start', 'finish', 'fail', 'nothing' or None) and its job."""
        kind = event.get("event")
        now = float(event.get("time", time.time()))
        if kind == "job_info":
            job = Job(rule=str(event["rule_name"]), jobid=str(event["jobid"]),
                      wildcards={str(k): str(v) for k, v in (event.get("wildcards") or {}).items()},
                      log=_first(event.get("log")), started_at=now)
            if job.rule == "all":
                return None, None
            self.running[job.jobid] = job
            self.started[job.jobid] = job
            return "start", job
        if kind == "job_finished":
            job = self.running.pop(str(event.get("job_id")), None)
            if job is not None and job.started_at is not None:
                self.finished[job.key()] = now - job.started_at
            return None, job
        if kind == "progress":
            self.done, self.total = int(event["done"]), int(event["total"])
            return "finish", None
        if kind == "job_error":
            jobid = str(event.get("jobid"))
            started = self.running.pop(jobid, None) or self.started.get(jobid)
            # the rule's log first; a cluster executor adds its own job log after it
            job = Job(rule=str(event.get("rule_name")), jobid=jobid, log=_first(event.get("log")),
                      wildcards=dict(started.wildcards) if started else {})
            if started is not None:
                job.log = job.log or started.log
            if any(f.jobid == job.jobid and f.rule == job.rule for f in self.failed):
                return None, job
            self.failed.append(job)
            return "fail", job
        if kind == "run_info":
            lines = str(event.get("msg", "")).splitlines()
            self.job_stats = [ln for ln in lines[1:] if ln.strip()] if lines[:1] == ["Job stats:"] else lines
            self.planned = {str(k): int(v) for k, v in (event.get("stats") or {}).items() if k not in ("all", "total")}
            return None, None
        if str(event.get("msg", "")).startswith("Nothing to be done"):
            self.nothing_to_do = True
            return "nothing", None
        return None, None

    def failures(self) -> list[JobFailure]:
        out = []
        for job in self.failed:
            log = (self.run_dir / job.log) if job.log else None
            out.append(JobFailure(job.rule, job.wildcards, log, error_line(log)))
        return out


def _first(logs: Any) -> str | None:
    if isinstance(logs, str):
        return logs or None
    return str(logs[0]) if logs else None


class EventReader:
    """Reads the JSON lines a running Snakemake appends to the events file, from where it stood
    when the pass started (complete lines only)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.offset = path.stat().st_size if path.exists() else 0
        self._partial = b""

    def read(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        with open(self.path, "rb") as f:
            f.seek(self.offset)
            data = f.read()
        self.offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()
        out = []
        for line in lines:
            try:
                out.append(json.loads(line))
            except ValueError:
                continue  # not an event (a torn line from a killed Snakemake)
        return out


def error_line(log: Path | None) -> str:
    """The stage's one-line error from a job log (the last 'error:' line, else the last line)."""
    if log is None or not log.exists():
        return "failed (no log)" + _disk_note(log)
    lines = [ln.strip() for ln in log.read_text(errors="replace").splitlines() if ln.strip()]
    for ln in reversed(lines):
        if "error:" in ln:
            return ln
    return lines[-1] if lines else "failed (empty log)" + _disk_note(log)


LOW_DISK_BYTES = 1 << 20


def _disk_note(log: Path | None) -> str:
    """Why a job may have left no log: its file system is (nearly) full."""
    if log is None:
        return ""
    folder = next((p for p in [log, *log.parents] if p.exists()), None)
    if folder is None:
        return ""
    st = os.statvfs(folder)
    free = st.f_bavail * st.f_frsize
    return f"; {folder}: no space left on device ({free // 1024} kB free)" if free < LOW_DISK_BYTES else ""


# ---- the plan and the ETA ------------------------------------------------------------------------

@dataclass(frozen=True)
class PlannedJob:
    rule: str
    segment: str  # segment folder name
    pedestrian: str | None  # pedestrian folder name (per-pedestrian jobs)
    cpu_s: float  # predicted CPU s (pacerplus.pipeline.eta)

    def key(self) -> tuple[str, str | None, str | None]:
        return self.rule, self.segment, self.pedestrian


PER_SEGMENT_RULES = ("ingest", "terrain", "evaluate", "report")


def planned_work(run_dir: Path, segments: list[str], until: str, only: tuple[str, ...] = (),
                 config: dict[str, Any] | None = None) -> list[PlannedJob] | None:
    """Every job a full run plans with its predicted CPU s; None while a segment's pedestrians are
    not known yet (ingest's segment.json not written)."""
    jobs: list[PlannedJob] = []
    for seg in segments:
        seg_jobs = _segment_plan(run_dir, seg, until, only, config)
        if seg_jobs is None:
            return None
        jobs += seg_jobs
    return jobs


def _segment_plan(run_dir: Path, segment: str, until: str, only: tuple[str, ...],
                  config: dict[str, Any] | None) -> list[PlannedJob] | None:
    upto = STAGES[: STAGES.index(until) + 1]
    folder = path_component(segment)
    try:
        info = read_segment(run_dir / folder)
        peds = [p for p in info["pedestrians"] if not only or p in only]
    except Exception:  # noqa: BLE001 - not written yet, half-written or bad: no plan for it yet
        return None
    seg_seconds = float(info.get("duration_s", 0.0))
    ped_info = info.get("pedestrian_info", {})
    seconds = {p: pedestrian_seconds(ped_info[p]) if p in ped_info else seg_seconds for p in peds}
    jobs = []
    for rule in [s for s in upto if s in PER_SEGMENT_RULES]:
        span = seg_seconds if rule in SEGMENT_SECONDS else sum(seconds.values())
        jobs.append(PlannedJob(rule, folder, None, job_cost(rule, span, config)))
    for rule in ["ingest_pedestrian"] + [s for s in upto if s not in PER_SEGMENT_RULES]:
        jobs += [PlannedJob(rule, folder, path_component(p), job_cost(rule, seconds[p], config)) for p in peds]
    return jobs


def planned_jobs(run_dir: Path, segments: list[str], until: str, only: tuple[str, ...] = ()) -> dict[str, int]:
    """Rule -> jobs a full run plans (pedestrians from ingest's segment.json once written)."""
    upto = STAGES[: STAGES.index(until) + 1]
    per_segment = [s for s in upto if s in PER_SEGMENT_RULES]
    counts = {r: 0 for r in per_segment + ["ingest_pedestrian"] + [s for s in upto if s not in PER_SEGMENT_RULES]}
    for seg in segments:
        jobs = _segment_plan(run_dir, seg, until, only, None)
        for rule in [j.rule for j in jobs] if jobs is not None else per_segment:
            counts[rule] += 1
    return counts


def remaining_work(plan: list[PlannedJob], follower: EventFollower, now: float) -> list[tuple[str, float]]:
    """(rule, CPU s still to spend) of the jobs of this pass not finished yet. When Snakemake's
    job stats already cover the pedestrians' jobs (ingest is not planned: the pedestrians were
    known when the pass began), only as many jobs per rule as it plans, at the rule's mean cost."""
    left: list[tuple[str, float]] = []
    if follower.planned is not None and "ingest" not in follower.planned:
        costs: dict[str, list[float]] = {}
        for j in plan:
            costs.setdefault(j.rule, []).append(j.cpu_s)
        for rule, count in follower.planned.items():
            rule_costs = costs.get(rule) or [job_cost(rule, 0.0)]
            mean = sum(rule_costs) / len(rule_costs)
            spent = [now - j.started_at for j in follower.running.values() if j.rule == rule and j.started_at]
            todo = max(count - sum(1 for k in follower.finished if k[0] == rule), 0)
            left += [(rule, max(mean - (spent[i] if i < len(spent) else 0.0), 0.0)) for i in range(todo)]
        return left
    running = {j.key(): j for j in follower.running.values()}
    for j in plan:
        if j.key() in follower.finished:
            continue
        run = running.get(j.key())
        spent = now - run.started_at if run is not None and run.started_at is not None else 0.0
        left.append((j.rule, max(j.cpu_s - spent, 0.0)))
    return left


# ---- progress display ----------------------------------------------------------------------------

class Progress:
    """A rich progress bar (terminal) or one line per event (pipes, tests): stage, pedestrian, ETA."""

    def __init__(self, console: object | None = None, plan: Callable[[], list[PlannedJob] | None] | None = None,
                 parallel: int = 1) -> None:
        from rich.console import Console

        self.plan = plan  # the run's jobs with their predicted CPU s (for the ETA)
        self.dry_run = False
        self.parallel = parallel
        self.console = console or Console(stderr=True, soft_wrap=True)
        self._live = None
        if self.console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as RichProgress
            from rich.progress import SpinnerColumn, TextColumn, TimeElapsedColumn

            self._live = RichProgress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                      MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("ETA {task.fields[eta]}"),
                                      console=self.console, transient=False)
            self._task = self._live.add_task("starting", total=None, eta="-")
            self._live.start()

    def eta(self, follower: EventFollower) -> str:
        """Time to go: the jobs not finished at their predicted CPU s (pacerplus.pipeline.eta), over
        the cores, times the measured / predicted time of the jobs finished so far."""
        plan = self.plan() if self.plan is not None else None
        if plan is None:
            return "-"
        now = time.time()
        predicted = {j.key(): j.cpu_s for j in plan}
        speed = observed_speed((wall, predicted[k]) for k, wall in follower.finished.items() if k in predicted)
        return format_seconds(eta_seconds(remaining_work(plan, follower, now), self.parallel, speed))

    def update(self, event: str | None, follower: EventFollower, job: Job | None = None) -> None:
        running = ", ".join(sorted(j.label() for j in follower.running.values())) or "-"
        if self._live is not None:
            self._live.update(self._task, description=f"running: {running}", completed=follower.done,
                              total=follower.total or None, eta=self.eta(follower))
            if event == "nothing":
                self._live.console.print("up to date: nothing to run")
            if event == "fail" and job is not None:
                self._live.console.print(f"[red]failed[/red] {job.label()} ({_where(job)})")
            return
        if event in ("start", "fail") and job is not None:
            verb = ("would run" if self.dry_run else "started") if event == "start" else "FAILED "
            eta = "" if self.dry_run else f" eta {self.eta(follower)}"
            self.console.print(f"[{follower.done}/{follower.total or '?'}] {verb} {job.label()} ({_where(job)}){eta}",
                               highlight=False)
        elif event == "nothing":
            self.console.print("up to date: nothing to run", highlight=False)
        elif event == "finish":
            self.console.print(f"[{follower.done}/{follower.total or '?'}] done; running: {running}; "
                               f"eta {self.eta(follower)}", highlight=False)

    def stop(self) -> None:
        if self._live is not None:
            self._live.stop()


def _where(job: Job) -> str:
    return ", ".join(f"{k}={v}" for k, v in job.wildcards.items()) or "-"


# ---- running -------------------------------------------------------------------------------------

def logger_plugin_path() -> Path:
    """The folder holding the logger plug-in package (pacerplus/pipeline/snakemake_plugins/)."""
    return Path(__file__).resolve().parent / "snakemake_plugins"


def _stream(cmd: list[str], follower: EventFollower, progress: Progress, raw_log: Path, events: Path,
            lock: RunFolderLock) -> int:
    """Run Snakemake in a process group of its own: its text output copied to `raw_log` (a thread),
    its events (`events`, the logger plug-in's file) followed here; SIGTERM / SIGINT end the whole
    group and raise Interrupted."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    headless_gl(env)  # stages render headless (report videos)
    # Snakemake finds logger plug-ins as top-level packages on sys.path: that folder alone goes on it
    env["PYTHONPATH"] = os.pathsep.join([str(logger_plugin_path()), *filter(None, [env.get("PYTHONPATH")])])
    raw_log.parent.mkdir(parents=True, exist_ok=True)
    reader = EventReader(events)
    tree = ProcessTree(cmd, env, on_start=lock.record_snakemake)

    def show(batch: list[dict[str, Any]]) -> None:
        for ev in batch:
            kind, job = follower.feed(ev)
            if kind is not None:
                progress.update(kind, follower, job)

    with open(raw_log, "a", buffering=1) as raw, tree as proc:
        assert proc.stdout is not None
        copier = _LineCopier(proc.stdout, raw)
        copier.start()
        while proc.poll() is None:
            show(reader.read())
            if copier.error is not None:  # e.g. a full disk: end the run as a write error
                raise copier.error
            time.sleep(EVENT_POLL_S)
        rc = proc.wait()
        copier.join()
        show(reader.read())
        if copier.error is not None:
            raise copier.error
    lock.record_snakemake(None)
    if tree.signum is not None:
        raise Interrupted(tree.signum)
    return rc


EVENT_POLL_S = 0.2


class _LineCopier(threading.Thread):
    """Copies Snakemake's text output to the raw log; after a write error it keeps reading (so
    Snakemake never blocks on a full pipe) and keeps the error for the caller."""

    def __init__(self, src: Any, dst: Any) -> None:
        super().__init__(daemon=True)
        self.src, self.dst = src, dst
        self.error: OSError | None = None

    def run(self) -> None:
        try:
            for line in self.src:
                if self.error is None:
                    try:
                        self.dst.write(line)
                    except OSError as exc:
                        self.error = exc
        except (OSError, ValueError):  # the pipe closed under us: the run is being ended
            pass


def check_inputs(opts: RunOptions) -> tuple[list[str], dict[str, str]]:
    """Fail early, in one line, on a bad config file, profile, stage name or log layout; returns
    the segments to run and, per segment left out (incomplete, or a name that cannot name a folder), why."""
    config = load_config(opts.config_file)
    profile_dir(opts.profile)
    for name, value in (("--until", opts.until), ("--force", opts.force)):
        if value is not None and value not in STAGES and value != "ingest_pedestrian":
            raise UsageError(f"{name} {value}: not a stage (stages: {', '.join(STAGES)})")
    found = scan_segments(opts.log)
    until = opts.until or STAGES[-1]
    preflight(config, STAGES[: STAGES.index(until) + 1])
    return found


MAX_PASSES = 4


def run_workflow(opts: RunOptions, progress: Progress | None = None,
                 on_pass: Callable[[int], None] | None = None) -> RunResult:
    """Run Snakemake; after failures, run again leaving out the failed segments/pedestrians so the
    rest finishes (Snakemake stops scheduling around a failed checkpoint even with --keep-going)."""
    segments, segment_problems = check_inputs(opts)
    run_dir = opts.out.resolve()
    try:
        run_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise folder_problem(exc, run_dir) from None
    with RunFolderLock(run_dir) as lock:
        try:
            return _run_locked(opts, segments, segment_problems, run_dir, lock, progress, on_pass)
        except OSError as exc:
            if exc.errno in WRITE_ERRNOS:
                raise folder_problem(exc, run_dir) from None
            raise


RUN_CONFIG = "pacerplus-config.yaml"


def run_config_copy(config_file: Path | None, run_dir: Path) -> Path:
    """The user's config copied to RUN/.snakemake/pacerplus-config.yaml (an empty mapping without
    one): every job's command names this one path, so the same settings from another file (or
    another path to it) rerun nothing; what a changed section reruns is decided by its settings hash."""
    copy = run_dir / ".snakemake" / RUN_CONFIG
    data = config_file.read_bytes() if config_file is not None else b"{}\n"
    if not copy.exists() or copy.read_bytes() != data:
        write_bytes(copy, data)
    return copy


def _run_locked(opts: RunOptions, segments: list[str], segment_problems: dict[str, str], run_dir: Path,
                lock: RunFolderLock, progress: Progress | None, on_pass: Callable[[int], None] | None) -> RunResult:
    opts = replace(opts, config_file=run_config_copy(opts.config_file, run_dir))
    progress = progress or Progress()
    until = opts.until or STAGES[-1]
    config = load_config(opts.config_file)
    progress.plan = lambda: planned_work(run_dir, segments, until, opts.pedestrians, config)
    progress.dry_run = opts.dry_run
    progress.parallel = max(1, opts.cores)  # most jobs use one thread (uses_threads in their declaration)
    raw_log = run_dir / "logs" / "snakemake.log"
    failures: list[JobFailure] = []
    skip_segments: set[str] = set()
    skip_pedestrians: set[str] = set()
    events = events_path(run_dir)
    follower = EventFollower(run_dir)
    rc = 0
    try:
        for n in range(1, MAX_PASSES + 1):
            if n > 1 and on_pass is not None:
                on_pass(n)
            follower = EventFollower(run_dir)
            cmd = snakemake_command(opts, exclude=sorted(skip_pedestrians), skip_segments=sorted(skip_segments))
            rc = _stream(cmd, follower, progress, raw_log, events, lock)
            new = follower.failures()
            failures += new
            if opts.dry_run or not new:
                break
            for f in new:
                seg = f.wildcards.get("segment")  # a segment folder name
                if seg is None:
                    continue
                if f.pedestrian is None:
                    skip_segments.add(seg)
                else:
                    skip_pedestrians.add(f"{seg}:{f.pedestrian}")
            if {path_component(s) for s in segments} <= skip_segments or not _worth_another_pass(new, until):
                break
    finally:
        progress.stop()
    if failures and rc == 0:
        rc = 1
    result = RunResult(rc, [] if opts.dry_run else failures, follower.done, follower.total, segments=segments)
    result.job_stats = follower.job_stats
    ran = [s for s in segments if path_component(s) not in skip_segments]
    result.unknown_pedestrians = _unknown_pedestrians(opts, run_dir, ran)
    result.refused = [f"segment {seg!r} left out: {why}" for seg, why in segment_problems.items()]
    result.refused += refused_pedestrians(run_dir, segments)
    return result


def refused_pedestrians(run_dir: Path, segments: list[str]) -> list[str]:
    """One line per pedestrian ingest left out because its id cannot name a folder."""
    out = []
    for seg in segments:
        if SEGMENT.path(run_dir / path_component(seg)).exists():
            for pid, why in read_segment(run_dir / path_component(seg)).get("refused_pedestrians", {}).items():
                out.append(f"segment {seg}: {why}")
    return out


def _worth_another_pass(new: list[JobFailure], until: str) -> bool:
    """Snakemake stops scheduling after a failed checkpoint (ingest); and a failed pedestrian keeps
    the segment-level stages after it (evaluate, report) from running. Otherwise --keep-going
    already ran everything that did not depend on the failed jobs."""
    if any(f.rule == "ingest" and f.pedestrian is None for f in new):
        return True
    return any(f.pedestrian is not None for f in new) and until in AGGREGATE_STAGES


def _unknown_pedestrians(opts: RunOptions, run_dir: Path, segments: list[str]) -> list[str]:
    if not opts.pedestrians:
        return []
    known: set[str] = set()
    for seg in segments:
        if not SEGMENT.path(run_dir / path_component(seg)).exists():
            return []  # cannot tell yet (dry run, or ingest failed)
        known |= set(read_segment(run_dir / path_component(seg))["pedestrians"])
    return [p for p in opts.pedestrians if p not in known]
