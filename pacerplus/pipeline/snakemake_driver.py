"""Run the pacerplus Snakefile with Snakemake's CLI (the venv's `python -m snakemake`), showing progress.

`run_workflow(options)` checks the log and config, clears a stale lock left by a killed run,
starts Snakemake with ``--keep-going --rerun-incomplete`` under an executor profile
(configs/profiles/<name>), follows its output to show which stage/pedestrian runs and an ETA,
and collects the failed jobs with the one-line error from each job's log. When per-pedestrian
jobs failed and the run goes on to evaluate/report, a second pass runs those segment-level
stages on the pedestrians that did finish. Snakemake itself decides what is up to date, so a
rerun with nothing changed runs nothing and a killed run resumes.
"""

from __future__ import annotations

import os
import re
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

from pacerplus.core.artefacts import read_json, write_bytes
from pacerplus.core.config import load_config
from pacerplus.core.errors import UsageError
from pacerplus.core.paths import CONFIG_DIR, SNAKEFILE
from pacerplus.pipeline.run_process import WRITE_ERRNOS, Interrupted, ProcessTree, RunFolderLock, folder_problem
from pacerplus.pipeline.registry import STAGES, preflight
from pacerplus.core.names import path_component
from pacerplus.io.waymo.reader import scan_segments

PROFILES_DIR = CONFIG_DIR / "profiles"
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


# ---- following Snakemake's output ----------------------------------------------------------------

_RULE = re.compile(r"^(?:local)?(?:rule|checkpoint) (\S+):$")
_ERROR = re.compile(r"^Error in rule (\S+):$")
_FIELD = re.compile(r"^\s+(jobid|wildcards|log|output|resources): (.*)$")
_FINISHED = re.compile(r"^Finished job(?:id)?:? (\d+)")
_STEPS = re.compile(r"^(\d+) of (\d+) steps")


@dataclass
class Job:
    rule: str
    jobid: str = ""
    wildcards: dict[str, str] = field(default_factory=dict)
    log: str | None = None
    started_at: float | None = None

    def label(self) -> str:
        ped = self.wildcards.get("pedestrian")
        return f"{self.rule} {ped}" if ped else self.rule


class OutputFollower:
    """Parses Snakemake's log lines into job starts, finishes, failures and step counts."""

    def __init__(self, run_dir: Path) -> None:
        self.run_dir = run_dir
        self.running: dict[str, Job] = {}
        self.started: dict[str, Job] = {}
        self.durations: dict[str, list[float]] = {}  # rule -> wall times of its finished jobs
        self.finished: dict[str, int] = {}
        self.failed: list[Job] = []
        self.done = 0
        self.total = 0
        self.job_stats: list[str] = []
        self._block: Job | None = None
        self._block_is_error = False
        self._in_stats = False
        self.nothing_to_do = False

    def feed(self, line: str) -> str | None:
        """Take one line; returns an event name ('start', 'finish', 'fail') when one happened."""
        line = line.rstrip("\n")
        event = None
        if line.startswith("Job stats:"):
            self._in_stats, self.job_stats = True, []
            return None
        if self._in_stats:
            if not line.strip():
                self._in_stats = False
            else:
                self.job_stats.append(line)
            return None
        m_rule, m_err = _RULE.match(line), _ERROR.match(line)
        if m_rule or m_err:
            event = self._close_block()
            self._block = Job(rule=(m_rule or m_err).group(1))
            self._block_is_error = bool(m_err)
            return event
        m = _FIELD.match(line)
        if m and self._block is not None:
            key, value = m.groups()
            if key == "jobid":
                self._block.jobid = value.strip()
            elif key == "wildcards":
                self._block.wildcards = dict(kv.split("=", 1) for kv in value.split(", ") if "=" in kv)
            elif key == "log":
                # the rule's log first; a cluster executor may add its own job log after ", "
                self._block.log = value.split(" (check log file")[0].split(", ")[0].strip()
            elif key == "resources" and not self._block_is_error:
                return self._close_block()  # the last field of a job block: the job has started
            return None
        event = self._close_block() if line.strip() == "" or not line.startswith(" ") else None
        if m := _FINISHED.match(line):
            job = self.running.pop(m.group(1), None)
            if job is not None and job.started_at is not None:
                self.durations.setdefault(job.rule, []).append(time.monotonic() - job.started_at)
                self.finished[job.rule] = self.finished.get(job.rule, 0) + 1
        if m := _STEPS.match(line):
            self.done, self.total = int(m.group(1)), int(m.group(2))
            event = "finish"
        if line.startswith("Nothing to be done"):
            self.nothing_to_do = True
            event = "nothing"
        return event

    def _close_block(self) -> str | None:
        job, self._block = self._block, None
        if job is None:
            return None
        if self._block_is_error:
            started = self.running.pop(job.jobid, None) or self.started.get(job.jobid)
            if started is not None:
                job.wildcards = job.wildcards or started.wildcards
                job.log = job.log or started.log
            if not any(f.jobid == job.jobid and f.rule == job.rule for f in self.failed):
                self.failed.append(job)
            return "fail"
        if job.rule != "all":
            job.started_at = time.monotonic()
            self.running[job.jobid] = job
            self.started[job.jobid] = job
            return "start"
        return None

    def close(self) -> None:
        self._close_block()

    def failures(self) -> list[JobFailure]:
        out = []
        for job in self.failed:
            log = (self.run_dir / job.log) if job.log else None
            out.append(JobFailure(job.rule, job.wildcards, log, error_line(log)))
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


# ---- progress display ----------------------------------------------------------------------------

class Progress:
    """A rich progress bar (terminal) or one line per event (pipes, tests): stage, pedestrian, ETA."""

    def __init__(self, console: object | None = None, plan: Callable[[], dict[str, int]] | None = None,
                 parallel: int = 1) -> None:
        from rich.console import Console

        self.plan = plan  # rule -> planned jobs (for the ETA)
        self.dry_run = False
        self.parallel = parallel
        self.console = console or Console(stderr=True, soft_wrap=True)
        self.start = time.monotonic()
        self._live = None
        if self.console.is_terminal:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress as RichProgress
            from rich.progress import SpinnerColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self._live = RichProgress(SpinnerColumn(), TextColumn("{task.description}"), BarColumn(),
                                      MofNCompleteColumn(), TimeElapsedColumn(), TextColumn("ETA"),
                                      TimeRemainingColumn(), console=self.console, transient=False)
            self._task = self._live.add_task("starting", total=None)
            self._live.start()

    def eta(self, follower: OutputFollower) -> str:
        """Remaining time: the planned jobs not yet finished, each at the mean time of its rule
        so far (rules not seen yet: RELATIVE_COST scaled by what was seen), over the parallelism."""
        if self.plan is None:
            return _fallback_eta(follower, time.monotonic() - self.start)
        planned = self.plan()
        seen = {r: sum(d) / len(d) for r, d in follower.durations.items() if d}
        if not seen:
            return "-"
        scale = sum(seen[r] / RELATIVE_COST.get(r, 1.0) for r in seen) / len(seen)
        left = 0.0
        for rule, count in planned.items():
            remaining = count - follower.finished.get(rule, 0)
            if remaining > 0:
                left += remaining * seen.get(rule, RELATIVE_COST.get(rule, 1.0) * scale)
        for job in follower.running.values():  # time already spent on running jobs
            if job.started_at is not None:
                left -= min(time.monotonic() - job.started_at, seen.get(job.rule, 0.0))
        return _seconds(max(left, 0.0) / max(self.parallel, 1))

    def update(self, event: str | None, follower: OutputFollower, job: Job | None = None) -> None:
        running = ", ".join(sorted(j.label() for j in follower.running.values())) or "-"
        if self._live is not None:
            self._live.update(self._task, description=f"running: {running}", completed=follower.done,
                              total=follower.total or None)
            if event == "nothing":
                self._live.console.print("up to date: nothing to run")
            if event == "fail" and job is not None:
                self._live.console.print(f"[red]failed[/red] {job.label()} ({_where(job)})")
            return
        if event in ("start", "fail") and job is not None:
            verb = ("would run" if self.dry_run else "started") if event == "start" else "FAILED "
            self.console.print(f"[{follower.done}/{follower.total or '?'}] {verb} {job.label()} ({_where(job)}) "
                               f"eta {self.eta(follower)}", highlight=False)
        elif event == "nothing":
            self.console.print("up to date: nothing to run", highlight=False)
        elif event == "finish":
            self.console.print(f"[{follower.done}/{follower.total or '?'}] done; running: {running}; "
                               f"eta {self.eta(follower)}", highlight=False)

    def stop(self) -> None:
        if self._live is not None:
            self._live.stop()


# Relative wall time of each rule's job, for the ETA before a rule's first job finished.
RELATIVE_COST = {"ingest": 1.0, "ingest_pedestrian": 0.5, "terrain": 3.0, "keypoints": 2.0, "pose3d": 6.0,
                 "masks": 1.5, "simulate": 20.0, "evaluate": 1.5, "report": 8.0}


def _seconds(s: float) -> str:
    s = int(round(s))
    return f"{s // 60}m{s % 60:02d}s" if s >= 60 else f"{s}s"


def _fallback_eta(follower: OutputFollower, elapsed: float) -> str:
    done, total = follower.done, follower.total
    if done <= 0 or total <= 0:
        return "-"
    return _seconds(elapsed / done * max(total - done, 0))


def planned_jobs(run_dir: Path, segments: list[str], until: str, only: tuple[str, ...] = ()) -> dict[str, int]:
    """Rule -> jobs a full run plans (pedestrians from ingest's segment.json once written)."""
    upto = STAGES[: STAGES.index(until) + 1]
    per_segment = [s for s in upto if s in ("ingest", "terrain", "evaluate", "report")]
    per_ped = ["ingest_pedestrian"] + [s for s in upto if s in ("keypoints", "pose3d", "masks", "simulate")]
    counts = {r: 0 for r in per_segment + per_ped}
    for seg in segments:
        for r in per_segment:
            counts[r] += 1
        path = run_dir / path_component(seg) / "ingest" / "segment.json"
        if path.exists():
            try:
                peds = [p for p in read_json(path)["pedestrians"] if not only or p in only]
            except Exception:  # noqa: BLE001 - a half-written or bad file: no plan for it yet
                peds = []
            for r in per_ped:
                counts[r] += len(peds)
    return counts


def _where(job: Job) -> str:
    return ", ".join(f"{k}={v}" for k, v in job.wildcards.items()) or "-"


# ---- running -------------------------------------------------------------------------------------

def _stream(cmd: list[str], follower: OutputFollower, progress: Progress, raw_log: Path,
            lock: RunFolderLock) -> int:
    """Run Snakemake in a process group of its own, following its output; SIGTERM / SIGINT end the
    whole group and raise Interrupted."""
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    env.setdefault("MUJOCO_GL", "osmesa")  # stages render headless (report videos)
    env.setdefault("PYOPENGL_PLATFORM", env["MUJOCO_GL"])
    raw_log.parent.mkdir(parents=True, exist_ok=True)
    tree = ProcessTree(cmd, env, on_start=lock.record_snakemake)
    with open(raw_log, "a", buffering=1) as raw, tree as proc:
        assert proc.stdout is not None
        for line in proc.stdout:
            raw.write(line)
            event = follower.feed(line)
            job = None
            if event == "start":
                job = list(follower.running.values())[-1]
            elif event == "fail":
                job = follower.failed[-1]
            progress.update(event, follower, job)
        follower.close()
        rc = proc.wait()
    lock.record_snakemake(None)
    if tree.signum is not None:
        raise Interrupted(tree.signum)
    return rc


def check_inputs(opts: RunOptions) -> tuple[list[str], dict[str, str]]:
    """Fail early, in one line, on a bad config file, profile, stage name or log layout; returns
    the segments to run and, per segment left out (incomplete, or a name that cannot name a folder), why."""
    config = load_config(opts.config_file)
    profile_dir(opts.profile)
    for name, value in (("--until", opts.until), ("--force", opts.force)):
        if value is not None and value not in STAGES and value != "ingest_pedestrian":
            raise UsageError(f"{name} {value}: not a stage (stages: {', '.join(STAGES)})")
    found = scan_segments(opts.log)
    until = opts.until or _last_available_stage()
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
    until = opts.until or _last_available_stage()
    progress.plan = lambda: planned_jobs(run_dir, segments, until, opts.pedestrians)
    progress.dry_run = opts.dry_run
    progress.parallel = max(1, opts.cores)  # most jobs use one thread (see threads_for in common.smk)
    raw_log = run_dir / "logs" / "snakemake.log"
    failures: list[JobFailure] = []
    skip_segments: set[str] = set()
    skip_pedestrians: set[str] = set()
    follower = OutputFollower(run_dir)
    rc = 0
    try:
        for n in range(1, MAX_PASSES + 1):
            if n > 1 and on_pass is not None:
                on_pass(n)
            follower = OutputFollower(run_dir)
            cmd = snakemake_command(opts, exclude=sorted(skip_pedestrians), skip_segments=sorted(skip_segments))
            rc = _stream(cmd, follower, progress, raw_log, lock)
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
        path = run_dir / path_component(seg) / "ingest" / "segment.json"
        if path.exists():
            for pid, why in read_json(path).get("refused_pedestrians", {}).items():
                out.append(f"segment {seg}: {why}")
    return out


def _worth_another_pass(new: list[JobFailure], until: str) -> bool:
    """Snakemake stops scheduling after a failed checkpoint (ingest); and a failed pedestrian keeps
    the segment-level stages after it (evaluate, report) from running. Otherwise --keep-going
    already ran everything that did not depend on the failed jobs."""
    if any(f.rule == "ingest" and f.pedestrian is None for f in new):
        return True
    return any(f.pedestrian is not None for f in new) and until in AGGREGATE_STAGES


def _last_available_stage() -> str:
    import importlib.util

    last = STAGES[0]
    for name in STAGES:
        if importlib.util.find_spec(f"pacerplus.stages.{name}") is None:
            break
        last = name
    return last


def _unknown_pedestrians(opts: RunOptions, run_dir: Path, segments: list[str]) -> list[str]:
    if not opts.pedestrians:
        return []
    known: set[str] = set()
    for seg in segments:
        path = run_dir / path_component(seg) / "ingest" / "segment.json"
        if not path.exists():
            return []  # cannot tell yet (dry run, or ingest failed)
        known |= set(read_json(path)["pedestrians"])
    return [p for p in opts.pedestrians if p not in known]
