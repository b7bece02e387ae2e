"""Evaluate and report on the real upstream stages' artefacts (synthetic `tiny` log -> ingest ... simulate).

The log is the `tiny` synthetic preset (2 s, rendered people): the io test log's pedestrians are
flat boxes that the keypoint model gives zero confidence, which pose3d refuses (no reference can
be fitted). The lidar keypoint labels are forced as the reference, as for a Waymo log without
ground truth.

Slow (the simulate stage searches): `make test-slow` or `pytest -m slow tests/test_evaluate_pipeline.py`.
"""

import numpy as np
import pytest

from pacerplus.core.artefacts import read_json, read_parquet
from pacerplus.core.config import load_config
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.synth.generate import generate_preset

SEGMENT_STAGES = ("ingest", "terrain")
PEDESTRIAN_STAGES = ("keypoints", "pose3d", "masks", "simulate")


@pytest.mark.slow
def test_evaluate_and_report_on_upstream_artefacts(tmp_path):
    log, run = tmp_path / "log", tmp_path / "run"
    ((seg, _),) = generate_preset("tiny", 0, log)
    config = load_config(None, {"report": {"max_video_seconds": 0.5, "panel_width": 96, "panel_height": 128},
                                "evaluate": {"reference": "lidar_hkp"}})
    for stage in SEGMENT_STAGES:
        run_stage(StageContext(stage, config, log, run, seg))
    peds = read_json(run / seg / "ingest" / "segment.json")["pedestrians"]
    for ped in peds:
        for stage in PEDESTRIAN_STAGES:
            run_stage(StageContext(stage, config, log, run, seg, ped))
    for stage in ("evaluate", "report"):
        run_stage(StageContext(stage, config, log, run, seg))
    rows = read_parquet(run / seg / "evaluate" / "metrics.parquet").to_pylist()
    assert {r["row"] for r in rows} == {"kinematic", "interpolated", "physics_full", "physics_masked"}
    assert {r["pedestrian"] for r in rows} == set(peds)
    kin = next(r for r in rows if r["row"] == "kinematic" and r["joints"] == "all")
    assert kin["reference"] == "lidar_hkp"  # forced: what a Waymo log without ground truth gets
    assert np.isfinite(kin["g_mpjpe_mm"]) and kin["g_mpjpe_mm"] > 0
    html = (run / seg / "report" / "index.html").read_text()
    assert html.count('<table class="metrics"') == 2 + len(peds)
    assert all((run / seg / "report" / "assets" / f"{p}_side_by_side.mp4").stat().st_size > 0 for p in peds)
