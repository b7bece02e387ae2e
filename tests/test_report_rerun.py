"""Optional rerun export: terrain, LiDAR, boxes and skeletons of a run in one .rrd file.

The mesh and bone helpers and the missing-package error need no rerun-sdk; only the export itself does."""

import importlib.util
import subprocess
import sys

import numpy as np
import pyarrow as pa
import pytest

from pacerplus.core.artefacts import write_json, write_parquet
from pacerplus.pipeline.cli import main
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.stages.report.rerun_export import bone_strips, terrain_mesh
from pacerplus.core.heightgrid import HeightGrid
from test_evaluate_stage import SEG, T0, evaluate, make_run

HAVE_RERUN = importlib.util.find_spec("rerun") is not None


def test_terrain_mesh_and_bones_shapes():
    grid = HeightGrid.flat((0.0, 0.0), 1.0, 0.25, z=0.3)
    verts, tris = terrain_mesh(grid)
    assert verts.shape == (16, 3) and np.allclose(verts[:, 2], 0.3)
    assert tris.shape == (2 * 9, 3) and tris.max() == 15
    assert bone_strips(np.arange(72, dtype=float).reshape(24, 3)).shape == (23, 2, 3)


def _run_with_log(tmp_path):
    log, run = make_run(tmp_path)
    test_log = write_test_log(log, segment=SEG, n_frames=3, n_pedestrians=1, seed=1)
    write_json(run / SEG / "ingest" / "segment.json", {"pedestrians": ["ped_a"], "origin_shift": [0.0, 0.0, 0.0]})
    t = T0 + 0.1 * np.arange(3)
    write_parquet(run / SEG / "ingest" / "tracks.parquet", pa.table({
        "t": t, "laser_object_id": ["ped_a"] * 3, "center_x": [0.0, 0.1, 0.2], "center_y": [0.0] * 3,
        "center_z": [0.9] * 3, "length": [0.5] * 3, "width": [0.5] * 3, "height": [1.8] * 3, "heading": [0.0] * 3}))
    evaluate(log, run)
    return log, run, test_log


@pytest.mark.skipif(HAVE_RERUN, reason="rerun-sdk is installed")
def test_without_rerun_sdk_the_export_is_a_one_line_error(tmp_path, capsys):
    log, run, _ = _run_with_log(tmp_path)
    out = tmp_path / "run.rrd"
    assert main(["report", str(run), "--rerun", str(out), "--log", str(log)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rerun-sdk" in err[0] and "Traceback" not in err[0]
    assert not out.exists()


@pytest.mark.skipif(not HAVE_RERUN, reason="rerun-sdk not installed (extra viz)")
def test_report_exports_a_rerun_recording(tmp_path, capsys):
    log, run, test_log = _run_with_log(tmp_path)
    out = tmp_path / "run.rrd"
    assert main(["report", str(run), "--rerun", str(out), "--log", str(log)]) == 0
    said = capsys.readouterr().out
    assert "1 pedestrian(s), 3 LiDAR frame(s)" in said
    assert len(test_log.timestamps) == 3
    printed = subprocess.run([sys.executable, "-m", "rerun", "rrd", "print", "--verbose", str(out)],
                             capture_output=True, text=True, timeout=120)
    assert printed.returncode == 0, printed.stderr[-1000:]
    for entity in ("seg0/terrain", "seg0/lidar", "seg0/boxes", "seg0/ped_a/reference", "seg0/ped_a/sim_masked",
                   "seg0/ped_a/ground_truth"):
        assert entity in printed.stdout, entity
