"""`pacerplus run` as a process: exit codes, one run per folder, SIGTERM ends the whole tree,
and a read-only or full run folder is one line naming the path."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pacerplus.pipeline.run_process import LOCK_FILE, SNAKEMAKE_PID
from pacerplus.io.waymo.testing import write_test_log
from run_artefacts import run_artefacts


def _run(*args, timeout=300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pacerplus", "run", *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


@pytest.fixture(scope="module")
def log(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("log")
    write_test_log(root, n_frames=5, n_pedestrians=1, seed=4)
    return root


def _processes_mentioning(text: str) -> list[int]:
    found = []
    for proc in Path("/proc").iterdir():
        if proc.name.isdigit() and int(proc.name) != os.getpid():
            try:
                if text.encode() in (proc / "cmdline").read_bytes():
                    found.append(int(proc.name))
            except OSError:
                pass
    return found


def test_exit_codes_tell_usage_from_input_errors(tmp_path) -> None:
    usage = _run(tmp_path, "--out", tmp_path / "run", "--no-such-option")
    assert usage.returncode == 2
    bad_log = _run(tmp_path / "missing", "--out", tmp_path / "run")
    assert bad_log.returncode == 3 and bad_log.stderr.strip().count("\n") == 0, bad_log.stderr


def test_a_folder_in_use_is_refused_with_the_holders_pid(log, tmp_path) -> None:
    meta = tmp_path / "run" / ".snakemake"
    meta.mkdir(parents=True)
    with open(meta / LOCK_FILE, "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        held.write("424242")
        held.flush()
        proc = _run(log, "--out", tmp_path / "run", "--until", "ingest")
    assert proc.returncode == 4, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert "another `pacerplus run` (pid 424242) is using this run folder" in line
    assert not (tmp_path / "run" / "test_segment_0000").exists()


def test_stale_locks_of_a_killed_run_are_recovered(log, tmp_path) -> None:
    meta = tmp_path / "run" / ".snakemake"
    (meta / "locks").mkdir(parents=True)
    (meta / LOCK_FILE).write_text("999999999")  # a driver that died: its flock went with it
    (meta / "locks" / "0.input.lock").write_text("stale")  # Snakemake's own lock, left behind
    (meta / SNAKEMAKE_PID).write_text("999999999")
    proc = _run(log, "--out", tmp_path / "run", "--until", "ingest")
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "run" / "test_segment_0000" / "ingest" / "segment.json").exists()


def test_a_snakemake_left_running_on_the_folder_is_refused(log, tmp_path) -> None:
    meta = tmp_path / "run" / ".snakemake"
    meta.mkdir(parents=True)
    orphan = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)", "snakemake"])
    try:
        (meta / SNAKEMAKE_PID).write_text(str(orphan.pid))
        proc = _run(log, "--out", tmp_path / "run", "--until", "ingest")
    finally:
        orphan.kill()
        orphan.wait()
    assert proc.returncode == 4 and f"a Snakemake of an earlier `pacerplus run` (pid {orphan.pid})" in proc.stderr
    again = _run(log, "--out", tmp_path / "run", "--until", "ingest")  # once it is gone, the run goes on
    assert again.returncode == 0, again.stderr


def test_sigterm_ends_snakemake_and_every_job_and_a_rerun_resumes(log, tmp_path) -> None:
    run_dir = tmp_path / "run"
    driver = subprocess.Popen([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(run_dir),
                               "--until", "ingest", "--cores", "1"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    assert driver.stderr is not None
    seen = []
    for line in driver.stderr:  # wait until a job runs
        seen.append(line)
        if "started" in line:
            break
    time.sleep(1.0)
    assert _processes_mentioning(str(run_dir)), seen  # Snakemake and its job are running
    driver.send_signal(signal.SIGTERM)
    rest = driver.stderr.read()
    assert driver.wait(timeout=60) == 143, rest
    assert "interrupted (SIGTERM)" in rest, rest
    deadline = time.monotonic() + 15
    while _processes_mentioning(str(run_dir)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert _processes_mentioning(str(run_dir)) == []  # no orphan Snakemake or job
    again = _run(log, "--out", run_dir, "--until", "ingest", "--cores", "1")
    assert again.returncode == 0, again.stderr
    clean = _run(log, "--out", tmp_path / "clean", "--until", "ingest", "--cores", "1")
    assert clean.returncode == 0, clean.stderr
    assert run_artefacts(run_dir) == run_artefacts(tmp_path / "clean")


def _mount_tmpfs(target: Path, options: str) -> None:
    target.mkdir(parents=True, exist_ok=True)
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(target)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({done.stderr.decode().strip()})")


def test_a_read_only_run_folder_is_one_line_naming_it(log, tmp_path) -> None:
    ro = tmp_path / "ro"
    _mount_tmpfs(ro, "ro,size=64k")
    try:
        proc = _run(log, "--out", ro / "run", "--until", "ingest")
    finally:
        subprocess.run(["umount", str(ro)], check=True)
    assert proc.returncode == 4, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert line == f"pacerplus run: error: {ro / 'run'}: cannot write: read-only file system"


def test_a_full_disk_is_named_per_job_and_the_run_resumes_once_space_is_freed(log, tmp_path) -> None:
    full = tmp_path / "full"
    _mount_tmpfs(full, "size=100k")  # a run to ingest writes ~200 kB
    try:
        proc = _run(log, "--out", full / "run", "--until", "ingest", "--cores", "1")
        # Where the disk fills decides who reports it: a job (exit 1, one line per failed job) or the
        # driver writing its own log (exit 4, one line); either names a path under RUN.
        assert proc.returncode in (1, 4) and "Traceback" not in proc.stderr, proc.stderr
        if proc.returncode == 1:
            failed = [ln for ln in proc.stderr.splitlines() if ln.startswith("  ") and "(segment=" in ln]
        else:
            failed = [ln for ln in proc.stderr.splitlines() if ln.startswith("pacerplus run: error:")]
            assert len(failed) == 1, proc.stderr
        assert failed and all("no space left on device" in ln for ln in failed), proc.stderr
        assert any(str(full / "run") in ln for ln in failed), proc.stderr  # the path is named
        subprocess.run(["mount", "-o", "remount,size=20m", str(full)], check=True)  # space freed
        again = _run(log, "--out", full / "run", "--until", "ingest", "--cores", "1")
        assert again.returncode == 0, again.stderr
        clean = _run(log, "--out", tmp_path / "clean", "--until", "ingest", "--cores", "1")
        assert run_artefacts(full / "run") == run_artefacts(tmp_path / "clean")
    finally:
        subprocess.run(["umount", str(full)], check=True)


def test_the_same_settings_from_another_config_file_rerun_nothing(log, tmp_path) -> None:
    first, second = tmp_path / "a.yaml", tmp_path / "elsewhere" / "b.yaml"
    second.parent.mkdir()
    for path in (first, second):
        path.write_text("masks: {threshold_on: 0.5}\n")
    run_dir = tmp_path / "run"
    done = _run(log, "--out", run_dir, "--until", "ingest", "--config", first)
    assert done.returncode == 0, done.stderr
    again = _run(log, "--out", run_dir, "--until", "ingest", "--config", second)
    assert again.returncode == 0 and "nothing to run" in again.stderr, again.stderr
    changed = _run(log, "--out", run_dir, "--until", "ingest", "--config", first, "--dry-run")
    assert changed.returncode == 0 and "nothing to run" in changed.stderr, changed.stderr
