"""Evaluate and report on what is not there: a segment with no pedestrians is an empty result (a
table saying so, exit 0 end to end), a damaged ground-truth .npz is one line naming it (exit 3)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from pacerplus.core.artefacts import read_json, read_npz, read_parquet
from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.core.errors import EXIT_INPUT, InputError
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log
from test_evaluate_stage import SEG, make_run

EMPTY = "Segment seg_none has no pedestrians (ingest/segment.json lists none): nothing to evaluate."


def test_a_segment_without_pedestrians_is_an_empty_result(tmp_path):
    log, run = tmp_path / "log", tmp_path / "run"
    write_test_log(log, segment="seg_none", n_frames=6, n_pedestrians=0)
    config = load_config(overrides={"report": {"video": False}})
    for stage in ("ingest", "terrain", "evaluate", "report"):
        run_stage(StageContext(stage, config, log, run, "seg_none"))
    seg = run / "seg_none"
    assert read_json(seg / "ingest" / "segment.json")["pedestrians"] == []
    terrain = read_json(seg / "terrain" / "terrain.json")
    assert terrain["source"] == "flat_fallback" and terrain["pedestrians"] == []
    assert terrain["fallback_reason"].endswith("segment.json: segment seg_none has no pedestrians")
    assert (seg / "evaluate" / "table.md").read_text() == f"# pacerplus evaluation: segment seg_none\n\n{EMPTY}\n"
    assert read_parquet(seg / "evaluate" / "metrics.parquet").num_rows == 0
    assert read_json(seg / "evaluate" / "evaluate.json")["pedestrians"] == {}
    assert read_json(seg / "evaluate" / "tables.json")["notes"] == [EMPTY]
    assert EMPTY in (seg / "report" / "index.html").read_text()


@pytest.mark.parametrize("damage, why", [(lambda b: b"", "(empty file)"),
                                         (lambda b: b[: len(b) // 2], "(truncated or corrupt: File is not a zip file)")])
def test_a_damaged_ground_truth_npz_is_one_line_naming_it(tmp_path, capsys, damage, why):
    log, run = make_run(tmp_path)
    gt = log / "ground_truth" / SEG / "pedestrians" / "ped_a.npz"
    gt.write_bytes(damage(gt.read_bytes()))
    with pytest.raises(InputError, match="ped_a.npz: not a readable .npz"):
        read_npz(gt)
    rc = main(["stage", "evaluate", "--log", str(log), "--run", str(run), "--segment", SEG])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_INPUT
    assert err[-1].endswith(f"ground_truth/{SEG}/pedestrians/ped_a.npz: not a readable .npz {why}")
    assert "Traceback" not in "\n".join(err)
    assert not (run / SEG / "evaluate" / "metrics.parquet").exists()


@pytest.mark.slow
def test_pacerplus_run_on_a_log_without_pedestrians_exits_0(tmp_path):
    write_test_log(tmp_path / "log", segment="seg_none", n_frames=6, n_pedestrians=0)
    proc = subprocess.run([sys.executable, "-m", "pacerplus", "run", str(tmp_path / "log"), "--out", str(tmp_path / "run"),
                           "--cores", "1"], capture_output=True, text=True, timeout=600,
                          env=dict(os.environ, MUJOCO_GL="osmesa"))
    assert proc.returncode == 0, proc.stderr
    assert EMPTY in proc.stdout and "failed" not in proc.stderr
    assert (tmp_path / "run" / "seg_none" / "report" / "index.html").exists()
