"""`pacerplus inspect`: the summary, and one clear line + exit 2 for each kind of bad log."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.pipeline.cli import main
from pacerplus.io.waymo.testing import write_test_log

SEG = "test_segment_0000"


@pytest.fixture()
def log(tmp_path):
    root = tmp_path / "log"
    write_test_log(root, segment=SEG, n_frames=6, n_pedestrians=2, cameras=(1, 2))
    return root


def _inspect(capsys, *args):
    rc = main(["inspect", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_summary_counts(log, capsys):
    rc, out, err = _inspect(capsys, log, "--json")
    assert rc == 0, err
    (s,) = json.loads(out)
    assert s["segment"] == SEG
    assert s["frames"] == 6
    assert s["duration_s"] == pytest.approx(0.5)
    assert [(c["name"], c["width"], c["height"], c["frames"]) for c in s["cameras"]] == [
        ("FRONT", 96, 64, 6), ("FRONT_LEFT", 96, 64, 6)]
    assert s["lidar_points_per_frame"]["TOP"]["min"] > 100
    assert [(p["id"], p["frames"]) for p in s["pedestrians"]] == [("ped_00", 6), ("ped_01", 5)]
    assert s["pedestrians_with_keypoints"] == 2
    rc, out, _ = _inspect(capsys, log)
    assert "ped_01" in out and "FRONT_LEFT 96x64" in out


def test_summary_without_keypoints(tmp_path, capsys):
    write_test_log(tmp_path, segment=SEG, n_frames=3, keypoints=False)
    # Keypoint components present but empty.
    (tmp_path / "camera_hkp").mkdir(exist_ok=True)
    from pacerplus.io.waymo.writer import write_component
    write_component(tmp_path, SEG, "camera_hkp", [])
    write_component(tmp_path, SEG, "lidar_hkp", [])
    rc, out, err = _inspect(capsys, tmp_path, "--json")
    assert rc == 0, err
    assert json.loads(out)[0]["pedestrians_with_keypoints"] == 0


def test_keypoint_components_are_optional(log, capsys):
    shutil.rmtree(log / "camera_hkp")
    shutil.rmtree(log / "lidar_hkp")
    rc, out, err = _inspect(capsys, log, "--json")
    assert rc == 0, err
    (s,) = json.loads(out)
    assert s["pedestrians_with_keypoints"] == 0
    assert s["optional_components"]["camera_hkp"] is False


def _bad(capsys, root, *must_contain):
    rc, out, err = _inspect(capsys, root)
    assert rc == 3
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    for text in must_contain:
        assert text in lines[0], lines[0]
    return lines[0]


def test_missing_log_folder(tmp_path, capsys):
    _bad(capsys, tmp_path / "nope", "nope", "log folder not found")


def test_missing_component_folder(log, capsys):
    shutil.rmtree(log / "lidar_box")
    _bad(capsys, log, "lidar_box", "component folder 'lidar_box' missing")


def test_missing_component_file_for_segment(log, capsys):
    (log / "vehicle_pose" / f"{SEG}.parquet").rename(log / "vehicle_pose" / "other_segment.parquet")
    _bad(capsys, log, "segment names differ between components")


def test_truncated_parquet(log, capsys):
    path = log / "lidar_box" / f"{SEG}.parquet"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    _bad(capsys, log, str(path), "truncated or not Parquet")


def test_not_parquet(log, capsys):
    path = log / "camera_calibration" / f"{SEG}.parquet"
    path.write_text("this is not parquet\n")
    _bad(capsys, log, str(path), "not a readable Parquet file")


def test_missing_required_column(log, capsys):
    path = log / "lidar_box" / f"{SEG}.parquet"
    table = pq.read_table(path)
    pq.write_table(table.drop_columns(["[LiDARBoxComponent].box.heading"]), path)
    _bad(capsys, log, str(path), "missing required column '[LiDARBoxComponent].box.heading'")


def test_missing_optional_column_is_fine(log, capsys):
    path = log / "lidar_box" / f"{SEG}.parquet"
    table = pq.read_table(path)
    pq.write_table(table.drop_columns(["[LiDARBoxComponent].speed.x"]), path)
    rc, _, err = _inspect(capsys, log)
    assert rc == 0, err


def test_wrong_column_type(log, capsys):
    path = log / "vehicle_pose" / f"{SEG}.parquet"
    table = pq.read_table(path)
    i = table.schema.get_field_index("key.frame_timestamp_micros")
    table = table.set_column(i, "key.frame_timestamp_micros", table.column(i).cast(pa.string()))
    pq.write_table(table, path)
    _bad(capsys, log, str(path), "'key.frame_timestamp_micros' has type string, expected int64")


def test_segment_name_mismatch_inside_file(log, capsys):
    path = log / "lidar" / f"{SEG}.parquet"
    table = pq.read_table(path)
    i = table.schema.get_field_index("key.segment_context_name")
    table = table.set_column(i, "key.segment_context_name", pa.array(["another_segment"] * table.num_rows))
    pq.write_table(table, path)
    _bad(capsys, log, str(path), "'another_segment', expected 'test_segment_0000'")


def test_console_script_exit_code(log, tmp_path):
    shutil.rmtree(log / "camera_image")
    proc = subprocess.run([sys.executable, "-m", "pacerplus", "inspect", str(log)], capture_output=True, text=True)
    assert proc.returncode == 3
    assert proc.stderr.strip().count("\n") == 0
    assert "camera_image" in proc.stderr
