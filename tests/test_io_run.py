"""`pacerplus run` through Snakemake (up to ingest): rerun, resume after SIGKILL, failures, options, profiles."""

from __future__ import annotations

import importlib.util
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.core.paths import PROFILES_DIR
from pacerplus.pipeline.snakemake_driver import EventFollower, error_line
from pacerplus.io.waymo.testing import write_test_log
from run_artefacts import run_artefacts


def _pacerplus(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "pacerplus", "run", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def two_segments(tmp_path_factory):
    root = tmp_path_factory.mktemp("log2")
    write_test_log(root, segment="seg_a", n_frames=6, n_pedestrians=2, seed=0)
    write_test_log(root, segment="seg_b", n_frames=6, n_pedestrians=1, seed=1)
    return root


@pytest.mark.slow
def test_run_then_rerun_does_nothing_then_force(two_segments, tmp_path):
    run_dir = tmp_path / "run"
    # The default profile (PROFILES_DIR / "local") with its executor named explicitly.
    proc = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--cores", "2", "--executor", "local")
    assert proc.returncode == 0, proc.stderr
    assert str(PROFILES_DIR / "local") in (run_dir / "logs" / "snakemake.log").read_text()
    files = run_artefacts(run_dir)
    for seg in ("seg_a", "seg_b"):
        assert f"{seg}/ingest/segment.json" in files and f"{seg}/ingest/tracks.parquet" in files
        assert f"{seg}/ingest/ped_00/track.json" in files
    assert "seg_a/ingest/ped_01/track.json" in files and "seg_b/ingest/ped_01/track.json" not in files
    assert "started ingest" in proc.stderr and "eta" in proc.stderr, proc.stderr
    mtimes = {p: p.stat().st_mtime_ns for p in run_dir.rglob("*.parquet")}
    again = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest")
    assert again.returncode == 0, again.stderr
    assert "nothing to run" in again.stderr, again.stderr
    assert {p: p.stat().st_mtime_ns for p in run_dir.rglob("*.parquet")} == mtimes
    forced = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--force", "ingest")
    assert forced.returncode == 0, forced.stderr
    assert all(p.stat().st_mtime_ns != m for p, m in mtimes.items()), forced.stderr
    assert run_artefacts(run_dir) == files  # same inputs -> identical artefacts (bar the config hash)


def test_rerun_does_nothing_and_a_killed_run_resumes_to_the_same_artefacts(tmp_path):
    log = tmp_path / "log"
    for i in range(2):
        write_test_log(log, segment=f"seg_{i}", n_frames=5, n_pedestrians=1, seed=10 + i)
    reference = tmp_path / "reference"
    # Under the default profile (PROFILES_DIR / "local"), its executor named explicitly.
    first = _pacerplus(log, "--out", reference, "--until", "ingest", "--cores", "1", "--executor", "local")
    assert first.returncode == 0, first.stderr
    assert "started ingest" in first.stderr and "eta" in first.stderr, first.stderr
    assert str(PROFILES_DIR / "local") in (reference / "logs" / "snakemake.log").read_text()
    want = run_artefacts(reference)
    assert {"seg_0/ingest/segment.json", "seg_1/ingest/tracks.parquet", "seg_1/ingest/ped_00/track.json"} <= set(want)
    mtimes = {p: p.stat().st_mtime_ns for p in reference.rglob("*.parquet")}
    again = _pacerplus(log, "--out", reference, "--until", "ingest")
    assert again.returncode == 0 and "nothing to run" in again.stderr, again.stderr
    assert {p: p.stat().st_mtime_ns for p in reference.rglob("*.parquet")} == mtimes

    run_dir = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(run_dir),
                             "--until", "ingest", "--cores", "1"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while not list(run_dir.glob("seg_*/ingest/segment.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver, Snakemake and the running stage job
    proc.wait()
    assert 0 < len(run_artefacts(run_dir)) < len(want)  # killed midway
    resumed = _pacerplus(log, "--out", run_dir, "--until", "ingest", "--cores", "1")
    assert resumed.returncode == 0, resumed.stderr
    assert run_artefacts(run_dir) == want
    assert not list(run_dir.rglob(".*.tmp"))


@pytest.mark.slow
def test_failures_are_summarised_and_others_finish(tmp_path):
    log = tmp_path / "log"
    write_test_log(log, segment="seg_ok", n_frames=6, n_pedestrians=2)
    write_test_log(log, segment="seg_truncated", n_frames=6, n_pedestrians=1)
    # seg_ok: NaN in ped_01's box.
    path = log / "lidar_box" / "seg_ok.parquet"
    table = pq.read_table(path)
    col = "[LiDARBoxComponent].size.y".replace("size", "box.size")
    ids = table.column("key.laser_object_id").to_pylist()
    values = table.column(col).to_pylist()
    values[ids.index("ped_01")] = float("nan")
    pq.write_table(table.set_column(table.schema.get_field_index(col), col, pa.array(values, pa.float64())), path)
    # seg_truncated: its lidar_box file cut in half.
    bad = log / "lidar_box" / "seg_truncated.parquet"
    bad.write_bytes(bad.read_bytes()[:200])
    run_dir = tmp_path / "run"
    proc = _pacerplus(log, "--out", run_dir, "--until", "ingest")
    assert proc.returncode == 1
    err = proc.stderr
    assert "2 job(s) failed" in err
    assert "ingest_pedestrian (segment=seg_ok, pedestrian=ped_01)" in err
    assert "lidar_box/seg_ok.parquet: pedestrian ped_01: non-finite" in err
    assert "ingest (segment=seg_truncated)" in err and "seg_truncated.parquet: not a readable Parquet file" in err
    assert (run_dir / "seg_ok" / "ingest" / "ped_00" / "track.json").exists()
    assert not (run_dir / "seg_ok" / "ingest" / "ped_01" / "track.json").exists()


@pytest.mark.slow
def test_pedestrian_filter_dry_run_and_unknown_ids(two_segments, tmp_path):
    run_dir = tmp_path / "run"
    dry = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--dry-run")
    assert dry.returncode == 0, dry.stderr
    assert not list(run_dir.glob("seg_*"))
    proc = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--pedestrians", "ped_01")
    assert proc.returncode == 0, proc.stderr
    assert sorted(str(p.relative_to(run_dir)) for p in run_dir.glob("seg_*/ingest/*/track.json")) == [
        "seg_a/ingest/ped_01/track.json"]
    unknown = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--pedestrians", "nobody")
    assert unknown.returncode == 1
    assert "pedestrian(s) nobody not found" in unknown.stderr


@pytest.mark.slow
def test_profile_from_a_folder_with_local_executor(two_segments, tmp_path):
    profile = tmp_path / "my_profile"
    profile.mkdir()
    (profile / "config.yaml").write_text(
        "executor: local\nlatency-wait: 1\ndefault-resources:\n  mem_mb: 100\n"
        "set-resources:\n  ingest:\n    mem_mb: 200\nset-threads:\n  ingest: 1\n")
    run_dir = tmp_path / "run"
    proc = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--profile", profile, "--executor", "local")
    assert proc.returncode == 0, proc.stderr
    log = (run_dir / "logs" / "snakemake.log").read_text()
    assert "mem_mb=200" in log  # the profile's per-rule resources were applied
    assert (run_dir / "seg_b" / "ingest" / "segment.json").exists()
    bad = _pacerplus(two_segments, "--out", run_dir, "--profile", tmp_path / "missing")
    assert bad.returncode == 2 and "no Snakemake profile" in bad.stderr


def test_bad_log_is_one_line(tmp_path):
    proc = _pacerplus(tmp_path / "nope", "--out", tmp_path / "run")
    assert proc.returncode == 3
    assert proc.stderr.strip().count("\n") == 0 and "log folder not found" in proc.stderr


def test_event_follower_reads_snakemake_events(tmp_path):
    """The logger plug-in's events (snakemake_logger_plugin_pacerplus) as starts, failures, steps."""
    (tmp_path / "logs").mkdir()
    (tmp_path / "logs" / "k.log").write_text("Traceback ...\npacerplus stage: error: x.parquet: bad\n")
    events = [
        {"event": "run_info", "msg": "Job stats:\njob          count\n---------  -------\ningest           1\n",
         "stats": {"ingest": 1, "total": 1}},
        {"event": "job_info", "jobid": 7, "rule_name": "keypoints", "wildcards": {"segment": "s", "pedestrian": "p1"},
         "log": ["logs/k.log"], "time": 10.0},
        {"event": "job_info", "jobid": 3, "rule_name": "terrain", "wildcards": {"segment": "s"}, "log": [], "time": 11.0},
        {"event": "job_error", "jobid": 7, "rule_name": "keypoints", "log": ["logs/k.log"], "time": 12.0},
        {"event": "job_finished", "job_id": 3, "time": 13.5},
        {"event": "progress", "done": 2, "total": 5},
    ]
    f = EventFollower(tmp_path)
    kinds = [f.feed(e)[0] for e in events]
    assert kinds == [None, "start", "start", "fail", None, "finish"]
    assert (f.done, f.total) == (2, 5)
    assert f.job_stats[-1].split() == ["ingest", "1"] and f.planned == {"ingest": 1}
    assert f.finished == {("terrain", "s", None): 2.5}
    (fail,) = f.failures()
    assert fail.rule == "keypoints" and fail.pedestrian == "p1"
    assert fail.message == "pacerplus stage: error: x.parquet: bad"
    assert error_line(None) == "failed (no log)"
    assert f.feed({"event": "info", "msg": "Nothing to be done (all requested files are present and up to date)."})[0] == "nothing"


def test_the_logger_plugin_writes_one_json_line_per_event(tmp_path):
    """Snakemake itself, with the plug-in the driver names: one JSON object per event."""
    from pacerplus.pipeline.snakemake_driver import logger_plugin_path

    (tmp_path / "Snakefile").write_text('rule all:\n    input: "a.txt"\n'
                                        'rule a:\n    output: "a.txt"\n    log: "a.log"\n    shell: "touch {output}"\n')
    env = dict(os.environ, PYTHONPATH=str(logger_plugin_path()))
    proc = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "1", "--logger", "pacerplus",
                           "--logger-pacerplus-path", "events.jsonl"], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    events = [json.loads(line) for line in (tmp_path / "events.jsonl").read_text().splitlines()]
    f = EventFollower(tmp_path)
    kinds = [f.feed(e)[0] for e in events]
    assert kinds.count("start") == 1 and kinds[-1] is None and "finish" in kinds
    assert (f.done, f.total) == (2, 2) and list(f.finished) == [("a", None, None)]
    assert "Job stats:" in proc.stderr  # Snakemake's own text output stays


@pytest.mark.slow
@pytest.mark.skipif(importlib.util.find_spec("snakemake_executor_plugin_slurm") is None,
                    reason="snakemake-executor-plugin-slurm not installed (pip install '.[cluster]')")
def test_slurm_profile_is_accepted_with_its_per_rule_resources(two_segments, tmp_path):
    run_dir = tmp_path / "run"
    proc = _pacerplus(two_segments, "--out", run_dir, "--until", "ingest", "--profile", "slurm", "--dry-run")
    assert proc.returncode == 0, proc.stderr
    log = (run_dir / "logs" / "snakemake.log").read_text()
    assert str(PROFILES_DIR / "slurm") in log
    assert "mem_mb=1000, " in log and ", runtime=15" in log  # the ingest declaration's memory, the profile's run time
    assert not list(run_dir.glob("seg_*"))


def test_planned_jobs_follow_the_ingest_pedestrian_list(tmp_path):
    from pacerplus.pipeline.snakemake_driver import planned_jobs

    before = planned_jobs(tmp_path, ["s1", "s2"], "simulate")
    assert before == {"ingest": 2, "terrain": 2, "ingest_pedestrian": 0, "keypoints": 0, "pose3d": 0,
                      "masks": 0, "simulate": 0}
    (tmp_path / "s1" / "ingest").mkdir(parents=True)
    (tmp_path / "s1" / "ingest" / "segment.json").write_text('{"pedestrians": ["a", "b", "c"]}')
    after = planned_jobs(tmp_path, ["s1", "s2"], "report", only=("a", "c"))
    assert after["simulate"] == 2 and after["ingest_pedestrian"] == 2 and after["report"] == 2
