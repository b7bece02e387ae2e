"""`pacerplus inspect LOG --check`: counts per problem and segment; exit 3 on an error-level
problem, 0 with warnings only; a clean segment beside a damaged one is reported clean."""

from __future__ import annotations

import json

import pyarrow as pa
import pyarrow.parquet as pq

from pacerplus.pipeline.cli import main
from pacerplus.core.errors import EXIT_INPUT
from pacerplus.io.waymo.testing import write_test_log

TS = "key.frame_timestamp_micros"


def _edit_box(root, segment, pid, row, col, fn):
    path = root / "lidar_box" / f"{segment}.parquet"
    table = pq.read_table(path)
    rows = [i for i, p in enumerate(table.column("key.laser_object_id").to_pylist()) if p == pid]
    values = table.column(col).to_pylist()
    values[rows[row]] = fn(values[rows[row]])
    i = table.schema.get_field_index(col)
    pq.write_table(table.set_column(i, col, pa.array(values, table.schema.field(col).type)), path)


def _inspect(capsys, *args):
    rc = main(["inspect", *map(str, args)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_damage_is_counted_per_problem_and_segment(tmp_path, capsys):
    log = tmp_path / "log"
    write_test_log(log, segment="seg_bad", n_frames=6, damaged_images={1: "corrupt", 3: "tiny", 4: "empty", 5: "tiny"})
    write_test_log(log, segment="seg_good", n_frames=6, seed=1)
    _edit_box(log, "seg_bad", "ped_00", 3, "[LiDARBoxComponent].box.center.x", lambda x: float("nan"))
    rc, out, err = _inspect(capsys, log, "--check", "--json")
    assert rc == EXIT_INPUT
    found = {s["segment"]: {(p["level"], p["component"], p["kind"]): p["count"] for p in s["check"]}
             for s in json.loads(out)}
    assert found == {"seg_good": {}, "seg_bad": {
        ("error", "camera_image", "decoder_warning"): 1, ("error", "camera_image", "wrong_size"): 2,
        ("error", "camera_image", "empty"): 1, ("error", "lidar_box", "non_finite"): 1}}
    assert err.strip().splitlines() == [
        f"pacerplus inspect: error: {log}: segment seg_bad: --check found camera_image decoder_warning 1, "
        "camera_image empty 1, camera_image wrong_size 2, lidar_box non_finite 1"]
    rc, out, _ = _inspect(capsys, log, "--check")
    assert ("  error   camera_image wrong_size: 2 (first: key.frame_timestamp_micros 1600000000300000, camera FRONT: "
            "1x1 image, calibration says 96x64)") in out.splitlines()
    assert "check     ok" in out  # seg_good
    # Without --check nothing is decoded: the same log summarises with exit 0.
    assert _inspect(capsys, log)[0] == 0


def test_warnings_only_exit_0(tmp_path, capsys):
    log = tmp_path / "log"
    write_test_log(log, segment="seg_w", n_frames=8)
    _edit_box(log, "seg_w", "ped_00", 2, "[LiDARBoxComponent].box.center.y", lambda y: y + 30.0)  # 30 m in 0.1 s
    _edit_box(log, "seg_w", "ped_01", 1, TS, lambda t: t + 3)  # a label at no frame
    rc, out, err = _inspect(capsys, log, "--check", "--json")
    assert rc == 0, err
    (s,) = json.loads(out)
    assert [(p["level"], p["component"], p["kind"], p["count"], p["first"]) for p in s["check"]] == [
        ("warning", "lidar_box", "implausible_speed", 1, f"pedestrian ped_00, {TS} 1600000000200000"),
        ("warning", "lidar_box", "not_a_frame", 1, f"pedestrian ped_01, {TS} 1600000000200003")]
    assert err == ""
