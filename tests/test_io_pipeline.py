"""The whole pipeline through `pacerplus run` (slow): bad inputs fail alone, SIGKILL at a random
point resumes to the same artefacts as an uninterrupted run (which also checks determinism)."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import yaml

from pacerplus.core.config import load_config
from pacerplus.io.waymo.testing import write_test_log
from run_artefacts import artefact_paths, run_artefacts

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def frozen_config(tmp_path_factory) -> Path:
    """Today's full config as a user file: runs minutes apart use the same settings even when
    someone edits configs/default.yaml in between."""
    path = tmp_path_factory.mktemp("config") / "frozen.yaml"
    path.write_text(yaml.safe_dump(load_config(None)))
    return path


def _run(log, out, config, *extra, timeout=900):
    env = dict(os.environ, MUJOCO_GL="osmesa")
    return subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(out), "--cores", "2",
                           "--config", str(config), *extra], capture_output=True, text=True, timeout=timeout, env=env)


def _set_column(path: Path, col: str, fn) -> None:
    table = pq.read_table(path)
    i = table.schema.get_field_index(col)
    values = fn(table, table.column(col).to_pylist())
    pq.write_table(table.set_column(i, col, pa.array(values, table.schema.field(col).type)), path)


def test_bad_inputs_fail_alone_with_a_summary(tmp_path, frozen_config):
    log = tmp_path / "log"
    write_test_log(log, segment="seg_a", n_frames=10, n_pedestrians=2, seed=1)
    write_test_log(log, segment="seg_b", n_frames=10, n_pedestrians=1, seed=2)

    def nan_for_ped_01(table, values):
        ids = table.column("key.laser_object_id").to_pylist()
        return [float("nan") if i == "ped_01" else v for i, v in zip(ids, values)]

    _set_column(log / "lidar_box" / "seg_a.parquet", "[LiDARBoxComponent].box.center.x", nan_for_ped_01)
    _set_column(log / "camera_image" / "seg_b.parquet", "[CameraImageComponent].image",
                lambda table, values: [b"not a jpeg"] * len(values))
    run_dir = tmp_path / "run"
    proc = _run(log, run_dir, frozen_config)
    assert proc.returncode == 1, proc.stderr
    err = proc.stderr
    assert "ingest_pedestrian (segment=seg_a, pedestrian=ped_01)" in err
    assert "lidar_box/seg_a.parquet: pedestrian ped_01: non-finite" in err
    assert "keypoints (segment=seg_b, pedestrian=ped_00)" in err and "camera_image/seg_b.parquet" in err
    # The good pedestrian went all the way; its segment was evaluated and reported.
    seg_a = run_dir / "seg_a"
    assert (seg_a / "simulate" / "ped_00" / "masked" / "sim.npz").exists()
    assert not (seg_a / "keypoints" / "ped_01").exists()
    assert (seg_a / "evaluate" / "table.md").exists() and (seg_a / "report" / "index.html").exists()
    assert "seg_a/evaluate/table.md" in proc.stdout


def test_sigkill_at_a_random_point_resumes_to_identical_artefacts(tmp_path, frozen_config):
    log = tmp_path / "log"
    write_test_log(log, segment="seg_k", n_frames=10, n_pedestrians=2, seed=4)
    reference = tmp_path / "reference"
    t_first = time.monotonic()
    first = _run(log, reference, frozen_config)
    t_first = time.monotonic() - t_first
    assert first.returncode == 0, first.stderr
    run_dir = tmp_path / "killed"
    # the kill point is a seeded share of the reference run's wall time, not a fixed delay (one
    # outlasts the whole run on an idle machine), and no earlier than the first artefact
    delay = random.Random(0).uniform(0.3, 0.7) * t_first
    env = dict(os.environ, MUJOCO_GL="osmesa")
    proc = subprocess.Popen([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(run_dir), "--cores", "2",
                             "--config", str(frozen_config)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env)
    start = time.monotonic()
    while proc.poll() is None and (time.monotonic() - start < delay or not artefact_paths(run_dir)):
        time.sleep(0.05)
    assert proc.poll() is None, "the run finished before the kill"
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(run_artefacts(run_dir)) < len(run_artefacts(reference))
    resumed = _run(log, run_dir, frozen_config)
    assert resumed.returncode == 0, resumed.stderr
    want, got = run_artefacts(reference), run_artefacts(run_dir)
    assert sorted(got) == sorted(want)
    differ = [k for k in want if want[k] != got[k]]
    assert not differ, " ".join(differ)
    again = _run(log, run_dir, frozen_config)
    assert again.returncode == 0 and "nothing to run" in again.stderr
