"""The report stage: a page with the tables, plots, thumbnails and a MuJoCo side-by-side video."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pyarrow as pa
import pytest

from pacerplus.core.artefacts import read_json, write_npz, write_parquet, write_png
from pacerplus.core.config import load_config
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log
from test_evaluate_stage import SEG, T, T0, evaluate, make_run

SMALL = {"report": {"panel_width": 64, "panel_height": 96, "max_video_seconds": 0.5}}


def report(log, run, overrides=None):
    config = load_config(None, {**SMALL, **(overrides or {})})
    run_stage(StageContext("report", config, log, run, SEG))
    return run / SEG / "report"


def add_keypoints(log, run, ped="ped_a"):
    """Overlay PNGs, a camera log with JPEG frames, and keypoints.npz boxes pointing into it."""
    test_log = write_test_log(log, segment=SEG, n_frames=4, n_pedestrians=1, image_size=(96, 64), seed=3)
    kp_dir = run / SEG / "keypoints" / ped
    rng = np.random.default_rng(0)
    for k in range(8):
        write_png(kp_dir / f"overlay_{k:03d}.png", rng.integers(0, 255, (40, 30, 3), dtype=np.uint8))
    stamps = test_log.timestamps
    write_npz(kp_dir / "keypoints.npz", timestamp_micros=stamps, camera=np.ones(len(stamps), np.int8),
              uv=np.zeros((len(stamps), 24, 2)), conf=np.ones((len(stamps), 24)),
              box=np.tile([20.0, 10.0, 60.0, 60.0], (len(stamps), 1)))
    t = T0 + 0.1 * np.arange(len(stamps))
    write_parquet(run / SEG / "ingest" / "frames.parquet", pa.table({"timestamp_micros": stamps, "t": t}))


def test_report_page_holds_tables_plots_thumbnails_and_video(tmp_path):
    log, run = make_run(tmp_path)
    add_keypoints(log, run)
    evaluate(log, run)
    out = report(log, run)
    html = (out / "index.html").read_text()
    assert html.count('<table class="metrics"') == 3  # main, split, and the pedestrian's breakdown
    assert 'data-table="pedestrian"' in html and "<td>physics_masked</td><td>0.0</td><td>20.0</td>" in html
    assert "Physics, masked (ours)" in html and "Reference: synthetic ground truth" in html
    assert html.count("data:image/png;base64,") >= 4 + 6  # mask, confidence, errors, terrain + 6 thumbnails
    assert "http://" not in html and "https://" not in html and "<script" not in html
    assert 'src="assets/ped_a_side_by_side.mp4"' in html
    for ext in ("md", "csv", "tex"):  # the report folder holds the tables in three formats
        assert (out / f"table.{ext}").read_bytes() == (run / SEG / "evaluate" / f"table.{ext}").read_bytes()
        assert f'href="table.{ext}"' in html
    meta = read_json(out / "report.json")
    assert "assets/ped_a_side_by_side.mp4" in meta["assets"]
    video = list(iio.imiter(out / "assets" / "ped_a_side_by_side.mp4"))
    assert len(video) == 15  # 0.5 s at 30 Hz
    assert video[0].shape == (96, 3 * 64, 3)
    # the camera panel is a crop of the log's image, not the grey "no camera crop" panel
    cam = video[0][:, :64].astype(float)
    assert cam.std() > 5.0
    # the body panels show a body: they differ from an empty terrain view somewhere in the middle
    assert video[0][:, 64:128].std() > 5.0
    # same inputs, same bytes: the page and the MP4
    first = {p.name: p.read_bytes() for p in (out / "index.html", out / "assets" / "ped_a_side_by_side.mp4")}
    report(log, run)
    assert {p.name: p.read_bytes() for p in (out / "index.html", out / "assets" / "ped_a_side_by_side.mp4")} == first


def test_report_without_video_and_overlays_says_so(tmp_path):
    log, run = make_run(tmp_path)
    evaluate(log, run)
    out = report(log, run, {"report": {**SMALL["report"], "video": False}})
    html = (out / "index.html").read_text()
    assert "<video" not in html
    assert "No keypoint overlays" in html
    first = (out / "index.html").read_bytes()
    report(log, run, {"report": {**SMALL["report"], "video": False}})
    assert (out / "index.html").read_bytes() == first  # deterministic page


def test_report_needs_the_evaluation(tmp_path):
    from pacerplus.core.errors import InputError

    log, run = make_run(tmp_path)
    with pytest.raises(InputError, match="tables.json"):
        report(log, run)


def test_pedestrian_breakdown_shows_the_fs_split_and_na_where_an_older_evaluate_lacks_it():
    from pacerplus.stages.report.stage import pedestrian_table

    base = {"pedestrian": "ped_a", "joints": "all", "reference": "ground_truth", "reference_joints": "all 24",
            "n_frames": 10, "mpjpe_mm": 1.0, "g_mpjpe_mm": 2.0, "pa_mpjpe_mm": 0.5, "accel_mm": 0.1, "fs_mm": 3.0,
            "fl_mm": 0.0, "float_mm": 0.0, "traj_m": 0.1, "fall_frames": 0}
    new = {**base, "row": "physics_masked", "fs_touchdown_mm": 0.5, "fs_stance_mm": 2.0, "fs_lift_off_mm": 0.5}
    old = {**base, "row": "kinematic"}  # written before the split existed
    table = pedestrian_table([new, old, {**new, "joints": "tracked"}], "ped_a")
    head = table["header"]
    assert head[head.index("FS") + 1:head.index("FS") + 4] == ["FS touchdown", "FS stance", "FS lift-off"]
    rows = {r[0]: dict(zip(head, r)) for r in table["rows"]}
    assert set(rows) == {"physics_masked", "kinematic"}  # whole body only
    assert [rows["physics_masked"][h] for h in ("FS", "FS touchdown", "FS stance", "FS lift-off")] == ["3.00", "0.50", "2.00", "0.50"]
    assert rows["kinematic"]["FS stance"] == "n/a" and rows["kinematic"]["FS"] == "3.00"
