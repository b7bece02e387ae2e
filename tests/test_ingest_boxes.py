"""Ingest drops physically implausible pedestrian boxes and label rows at no frame, and counts them
(segment.json); the pedestrian goes on with its other boxes, the others are untouched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.core.artefacts import read_json
from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.core.errors import EXIT_INPUT
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.plausibility import BoxLimits, row_problems, speed_outliers
from pacerplus.io.waymo.testing import write_test_log

SEG = "seg_boxes"
BOX = "[LiDARBoxComponent].box."
TS = "key.frame_timestamp_micros"
NONE = {"non_finite": 0, "size": 0, "range": 0, "speed": 0}


def _log(root: Path) -> Path:
    write_test_log(root, segment=SEG, n_frames=10, n_pedestrians=2, seed=7)
    return root


def _edit(root: Path, folder: str, pid: str, row: int, col: str, fn) -> None:
    """Apply `fn` to `col` of the `row`-th (time order) row of pedestrian `pid` in a component."""
    path = root / folder / f"{SEG}.parquet"
    table = pq.read_table(path)
    ids = table.column("key.laser_object_id").to_pylist()
    rows = [i for i, p in enumerate(ids) if p == pid]
    values = table.column(col).to_pylist()
    values[rows[row]] = fn(values[rows[row]])
    i = table.schema.get_field_index(col)
    pq.write_table(table.set_column(i, col, pa.array(values, table.schema.field(col).type)), path)


def _ingest(root: Path, run: Path) -> tuple[dict, pa.Table]:
    run_stage(StageContext("ingest", load_config(None), root, run, SEG))
    out = run / SEG / "ingest"
    return read_json(out / "segment.json"), pq.read_table(out / "tracks.parquet")


def _rows(tracks: pa.Table, pid: str) -> list[dict]:
    return [r for r in tracks.to_pylist() if r["laser_object_id"] == pid]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return _ingest(_log(tmp_path_factory.mktemp("log")), tmp_path_factory.mktemp("run"))


@pytest.mark.parametrize("col, fn, problem", [
    (BOX + "center.x", lambda x: x + 1000.0, "range"),  # a 1 km jump in one box: beyond the labels' reach
    (BOX + "center.x", lambda x: x + 30.0, "speed"),  # 30 m in 0.1 s
    (BOX + "center.y", lambda y: 1e15, "range"),
    (BOX + "size.z", lambda z: 40.0, "size"),
    (BOX + "heading", lambda h: float("inf"), "non_finite"),
])
def test_one_implausible_box_is_dropped_and_counted(clean, tmp_path, col, fn, problem):
    root = _log(tmp_path / "log")
    _edit(root, "lidar_box", "ped_00", 4, col, fn)
    seg, tracks = _ingest(root, tmp_path / "run")
    assert seg["implausible_boxes"] == {"ped_00": {**NONE, problem: 1}}
    assert seg["pedestrians"] == ["ped_00", "ped_01"] and seg["pedestrian_errors"] == {}
    clean_seg, clean_tracks = clean
    assert clean_seg["implausible_boxes"] == {}
    want = _rows(clean_tracks, "ped_00")
    got = _rows(tracks, "ped_00")
    assert [r["frame_index"] for r in got] == [r["frame_index"] for r in want if r["frame_index"] != 4]
    # The other boxes of ped_00 (speeds from the label) and the other pedestrian are untouched.
    assert got == [r for r in want if r["frame_index"] != 4]
    assert _rows(tracks, "ped_01") == _rows(clean_tracks, "ped_01")


def test_too_few_boxes_left_fail_that_pedestrian_in_one_line(tmp_path, capsys):
    root = _log(tmp_path / "log")
    for row in range(5):  # ped_01 has 9 boxes; 5 far off leave 4, fewer than min_track_frames=5
        _edit(root, "lidar_box", "ped_01", row, BOX + "center.x", lambda x: 1e6)
    seg, _ = _ingest(root, tmp_path / "run")
    assert seg["implausible_boxes"] == {"ped_01": {**NONE, "range": 5}}
    rc = main(["stage", "ingest", "--log", str(root), "--run", str(tmp_path / "run"), "--segment", SEG,
               "--pedestrian", "ped_01"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_INPUT
    assert err[-1].endswith(
        f"lidar_box/{SEG}.parquet: pedestrian ped_01: box farther than ingest.max_box_range=150 m from the vehicle "
        f"at {TS} 1600000000100000; 5 of 9 boxes dropped as implausible (range 5), 4 left, fewer than "
        "ingest.min_track_frames=5")
    assert main(["stage", "ingest", "--log", str(root), "--run", str(tmp_path / "run"), "--segment", SEG,
                 "--pedestrian", "ped_00"]) == 0


def test_a_label_row_at_no_frame_is_dropped_and_counted(clean, tmp_path):
    root = _log(tmp_path / "log")
    _edit(root, "lidar_box", "ped_00", 3, TS, lambda t: t + 1)
    _edit(root, "lidar_hkp", "ped_01", 0, TS, lambda t: t + 7)
    seg, tracks = _ingest(root, tmp_path / "run")
    assert seg["rows_not_in_frames"] == {"lidar_box": 1, "camera_box": 0, "camera_hkp": 0, "lidar_hkp": 1}
    assert clean[0]["rows_not_in_frames"] == {"lidar_box": 0, "camera_box": 0, "camera_hkp": 0, "lidar_hkp": 0}
    assert seg["pedestrians"] == ["ped_00", "ped_01"]
    assert seg["pedestrian_info"]["ped_00"]["frames"] == 9
    assert seg["pedestrian_info"]["ped_01"]["lidar_keypoint_frames"] == 8
    assert _rows(tracks, "ped_01") == _rows(clean[1], "ped_01")


def test_speed_outliers_keep_the_track_and_drop_the_odd_box():
    t = np.arange(8) * 0.1
    xy = np.column_stack([t * 1.2, np.zeros(8), np.zeros(8)])
    for k in (0, 3, 7):  # first, interior, last box far off
        moved = xy.copy()
        moved[k, 0] += 500.0
        assert np.flatnonzero(speed_outliers(t, moved, 12.0)).tolist() == [k]
    split = xy.copy()
    split[5:, 0] += 500.0  # two tracks under one id: the shorter piece goes
    assert np.flatnonzero(speed_outliers(t, split, 12.0)).tolist() == [5, 6, 7]
    assert not speed_outliers(t, xy, 12.0).any()
    limits = BoxLimits()
    probs = row_problems(np.array([[5.0, 0, 0], [np.nan, 0, 0], [5.0, 0, 0], [200.0, 0, 0], [5, 0, 0]]),
                         np.array([[0.6, 0.6, 1.8]] * 2 + [[0.6, 0.6, 9.0]] + [[0.6, 0.6, 1.8]] + [[0.6, -1, 1.8]]),
                         np.zeros(5), limits)
    assert probs.tolist() == ["", "non_finite", "size", "range", "non_finite"]
