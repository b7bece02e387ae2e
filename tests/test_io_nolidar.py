"""A camera-only log (no lidar / lidar_calibration): inspect, ingest and terrain cope; a bad lidar file still fails."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from pacerplus.pipeline.cli import main
from pacerplus.core.config import validate
from pacerplus.io.waymo.testing import write_test_log

SEG = "test_segment_0000"


@pytest.fixture(scope="module")
def camera_only(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("nolidar") / "log"
    write_test_log(root, segment=SEG, n_frames=6, n_pedestrians=2, lidar=False)
    assert not (root / "lidar").exists() and not (root / "lidar_calibration").exists()
    return root


@pytest.fixture()
def with_lidar(tmp_path: Path) -> Path:
    root = tmp_path / "log"
    write_test_log(root, segment=SEG, n_frames=4, n_pedestrians=1)
    return root


def _inspect(capsys, *args) -> tuple[int, str, str]:
    rc = main(["inspect", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def _one_line_error(capsys, root: Path) -> str:
    rc, _, err = _inspect(capsys, root)
    lines = err.strip().splitlines()
    assert rc == 3 and len(lines) == 1, err
    return lines[0]


def test_inspect_says_the_log_has_no_lidar(camera_only: Path, capsys) -> None:
    rc, out, err = _inspect(capsys, camera_only, "--json")
    assert rc == 0, err
    (s,) = json.loads(out)
    assert s["has_lidar"] is False and s["lidar_points_per_frame"] == {}
    assert s["optional_components"]["lidar"] is False and s["optional_components"]["lidar_calibration"] is False
    assert [(p["id"], p["frames"]) for p in s["pedestrians"]] == [("ped_00", 6), ("ped_01", 5)]
    rc, out, err = _inspect(capsys, camera_only)
    assert rc == 0, err
    assert "lidar     none (no LiDAR in this log" in out
    absent = next(line for line in out.splitlines() if line.startswith("absent (optional)"))
    assert "lidar," in absent and "lidar_calibration" in absent


def test_inspect_of_a_log_with_lidar_reports_it(with_lidar: Path, capsys) -> None:
    rc, out, err = _inspect(capsys, with_lidar, "--json")
    assert rc == 0, err
    (s,) = json.loads(out)
    assert s["has_lidar"] is True and s["lidar_points_per_frame"]["TOP"]["min"] > 100


def test_truncated_lidar_file_is_still_a_one_line_error(with_lidar: Path, capsys) -> None:
    path = with_lidar / "lidar" / f"{SEG}.parquet"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    line = _one_line_error(capsys, with_lidar)
    assert str(path) in line and "truncated or not Parquet" in line


def test_lidar_file_that_is_not_parquet_is_an_error(with_lidar: Path, capsys) -> None:
    path = with_lidar / "lidar_calibration" / f"{SEG}.parquet"
    path.write_text("not parquet\n")
    line = _one_line_error(capsys, with_lidar)
    assert str(path) in line and "not a readable Parquet file" in line


def test_lidar_missing_a_required_column_is_an_error(with_lidar: Path, capsys) -> None:
    path = with_lidar / "lidar" / f"{SEG}.parquet"
    column = "[LiDARComponent].range_image_return1.shape"
    table = pq.read_table(path)
    pq.write_table(table.drop_columns([column]), path)
    line = _one_line_error(capsys, with_lidar)
    assert str(path) in line and f"missing required column '{column}'" in line


def test_lidar_without_its_calibration_is_an_error(with_lidar: Path, capsys) -> None:
    shutil.rmtree(with_lidar / "lidar_calibration")
    line = _one_line_error(capsys, with_lidar)
    assert "lidar_calibration" in line and "needed to decode" in line


def test_calibration_without_lidar_is_a_camera_only_log(with_lidar: Path, capsys) -> None:
    shutil.rmtree(with_lidar / "lidar")
    rc, out, err = _inspect(capsys, with_lidar, "--json")
    assert rc == 0, err
    assert json.loads(out)[0]["has_lidar"] is False


def test_lidar_file_for_an_unknown_segment_is_an_error(with_lidar: Path, capsys) -> None:
    src = with_lidar / "lidar" / f"{SEG}.parquet"
    shutil.copy(src, with_lidar / "lidar" / "other_segment.parquet")
    line = _one_line_error(capsys, with_lidar)
    assert "other_segment" in line and "segment names differ" in line


def test_run_until_terrain_falls_back_to_flat_ground(camera_only: Path, tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "pacerplus", "run", str(camera_only), "--out", str(run_dir), "--until", "terrain",
         "--cores", "1"],
        capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    ingest = run_dir / SEG / "ingest"
    frames = pq.read_table(ingest / "frames.parquet")
    assert frames.num_rows == 6 and not any(frames.column("lidar").to_pylist())
    lidar = json.loads((ingest / "lidar.json").read_text())
    validate(lidar, "artefacts/ingest_lidar.schema.json", str(ingest / "lidar.json"))
    assert lidar["has_lidar"] is False and lidar["lasers"] == []
    assert json.loads((ingest / "segment.json").read_text())["lasers"] == []
    assert "no LiDAR" in (run_dir / "logs" / SEG / "ingest.log").read_text()
    terrain = json.loads((run_dir / SEG / "terrain" / "terrain.json").read_text())
    assert terrain["source"] == "flat_fallback"
    assert "no LiDAR" in terrain["fallback_reason"] and str(Path("lidar") / f"{SEG}.parquet") in terrain["fallback_reason"]
    assert terrain["observed_fraction"] == 0.0
    terrain_log = (run_dir / "logs" / SEG / "terrain.log").read_text()
    assert "WARNING" in terrain_log and "falls back to flat ground" in terrain_log
