"""The ingest stage on small logs written by the test helper."""

from __future__ import annotations

import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.core.artefacts import read_json
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.paths import SCHEMA_DIR
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import KEYPOINTS, write_test_log
from pacerplus.stages.ingest import stage as ingest

SEG = "seg_ingest"


def _run(log_root, run_dir, pedestrian=None, **overrides):
    config = load_config(None, {"ingest": overrides} if overrides else None)
    ctx = StageContext("ingest", config, log_root, run_dir, SEG, pedestrian)
    run_stage(ctx)
    return run_dir / SEG / "ingest"


@pytest.fixture(scope="module")
def ingested(tmp_path_factory):
    root = tmp_path_factory.mktemp("log")
    log = write_test_log(root, segment=SEG, n_frames=8, n_pedestrians=3, seed=5)
    out = _run(root, tmp_path_factory.mktemp("run"), origin_shift="first_pose")
    return log, out


def _table(out, name):
    return pq.read_table(out / name)


def test_artefacts_follow_the_column_specs(ingested):
    _, out = ingested
    spec = json.loads((SCHEMA_DIR / "artefacts" / "ingest_tables.columns.json").read_text())["tables"]
    for name, table_spec in spec.items():
        schema = pq.read_schema(out / name)
        assert schema.names == list(table_spec["columns"]), name
        assert schema.remove_metadata() == ingest.table_schema(name), name


def test_segment_time_base_and_origin(ingested):
    log, out = ingested
    seg = read_json(out / "segment.json")
    assert seg["frames"] == 8
    assert seg["t0_micros"] == int(log.timestamps[0])
    assert seg["t0"] == log.timestamps[0] / 1e6
    assert seg["duration_s"] == pytest.approx(0.7)
    np.testing.assert_allclose(seg["origin_shift"], log.world_from_vehicle[0, :3, 3])
    # Pedestrian k appears from frame k: 8, 7, 6 frames, all >= min_track_frames = 5.
    assert seg["pedestrians"] == ["ped_00", "ped_01", "ped_02"]
    assert {p: i["frames"] for p, i in seg["pedestrian_info"].items()} == {"ped_00": 8, "ped_01": 7, "ped_02": 6}
    frames = _table(out, "frames.parquet")
    assert frames.column("timestamp_micros").to_pylist() == log.timestamps.tolist()
    assert all(frames.column("image_FRONT").to_pylist()) and not any(frames.column("image_SIDE_LEFT").to_pylist())
    ego = _table(out, "ego_poses.parquet")
    poses = np.array(ego.column("world_from_vehicle").to_pylist()).reshape(-1, 4, 4)
    np.testing.assert_allclose(poses[:, :3, 3], log.world_from_vehicle[:, :3, 3] - seg["origin_shift"], atol=1e-9)
    np.testing.assert_allclose(ego.column("yaw").to_numpy(), 0.3)


def test_default_keeps_the_waymo_world_frame(ingested, tmp_path):
    log, _ = ingested
    out = _run(log.root, tmp_path)
    assert read_json(out / "segment.json")["origin_shift"] == [0.0, 0.0, 0.0]
    tracks = _table(out, "tracks.parquet")
    first = tracks.filter(pa.compute.equal(tracks.column("laser_object_id"), "ped_00"))
    np.testing.assert_allclose(first.column("center_x").to_numpy(), log.pedestrians["ped_00"][:, 0], atol=1e-9)


def test_tracks_in_world_frame(ingested):
    log, out = ingested
    seg = read_json(out / "segment.json")
    tracks = _table(out, "tracks.parquet")
    ids = tracks.column("laser_object_id").to_pylist()
    assert "car_00" not in ids
    assert ids == sorted(ids)
    for pid, truth in log.pedestrians.items():
        sel = [i for i, p in enumerate(ids) if p == pid]
        got = np.stack([tracks.column(c).to_numpy()[sel] for c in ("center_x", "center_y", "center_z")], axis=1)
        want = truth[~np.isnan(truth[:, 0])] - seg["origin_shift"]
        np.testing.assert_allclose(got, want, atol=1e-9)
        vel = np.stack([tracks.column(c).to_numpy()[sel] for c in ("speed_x", "speed_y", "speed_z")], axis=1)
        heading = tracks.column("heading").to_numpy()[sel]
        np.testing.assert_allclose(vel[:, :2], 1.2 * np.stack([np.cos(heading), np.sin(heading)], 1), atol=1e-9)
        # Velocity agrees with the motion of the centres.
        np.testing.assert_allclose(np.diff(got, axis=0) / 0.1, vel[1:], atol=1e-6)


def test_boxes2d_from_camera_labels_match_projection(ingested, tmp_path):
    log, out = ingested
    labelled = _table(out, "boxes2d.parquet")
    assert set(labelled.column("source").to_pylist()) == {"camera_box"}
    projected = _table(_run(log.root, tmp_path, boxes2d="projected"), "boxes2d.parquet")
    assert set(projected.column("source").to_pylist()) == {"projected"}
    key = lambda t: list(zip(t.column("laser_object_id").to_pylist(), t.column("frame_index").to_pylist()))  # noqa: E731
    assert key(labelled) == key(projected)
    for c in ("center_u", "center_v", "width_px", "height_px"):
        np.testing.assert_allclose(labelled.column(c).to_numpy(), projected.column(c).to_numpy(), atol=1e-6)


def test_projected_boxes_when_log_has_no_camera_labels(tmp_path):
    write_test_log(tmp_path / "log", segment=SEG, n_frames=6, n_pedestrians=1, camera_labels=False, keypoints=False)
    # Required components with no rows.
    from pacerplus.io.waymo.writer import write_component
    write_component(tmp_path / "log", SEG, "camera_box", [])  # required, may be empty; no keypoint components
    out = _run(tmp_path / "log", tmp_path / "run")
    seg = read_json(out / "segment.json")
    assert seg["boxes2d_source"] == "projected"
    boxes = _table(out, "boxes2d.parquet")
    assert boxes.num_rows > 0 and set(boxes.column("camera").to_pylist()) == {"FRONT"}
    assert _table(out, "hkp_lidar.parquet").num_rows == 0
    assert _table(out, "hkp_camera.parquet").num_rows == 0


def test_keypoint_labels(ingested):
    log, out = ingested
    seg = read_json(out / "segment.json")
    lidar = _table(out, "hkp_lidar.parquet")
    assert lidar.num_rows == (8 + 7 + 6) * len(KEYPOINTS)
    tracks = _table(out, "tracks.parquet")
    first = lidar.filter(pa.compute.equal(lidar.column("laser_object_id"), "ped_00")).slice(0, len(KEYPOINTS))
    centre = np.array([tracks.column(c)[0].as_py() for c in ("center_x", "center_y", "center_z")])
    heights = dict(zip(first.column("type").to_pylist(), first.column("z").to_pylist()))
    for kp, h in KEYPOINTS.items():
        assert heights[kp] == pytest.approx(centre[2] - 0.9 + h)
    cam = _table(out, "hkp_camera.parquet")
    assert cam.num_rows > 0
    assert set(cam.column("laser_object_id").to_pylist()) <= set(seg["pedestrians"])
    assert cam.column("occluded").to_pylist().count(True) > 0
    assert all(seg["pedestrian_info"][p]["lidar_keypoint_frames"] == seg["pedestrian_info"][p]["frames"] for p in seg["pedestrians"])


def test_short_tracks_are_dropped(ingested, tmp_path):
    log, _ = ingested
    seg = read_json(_run(log.root, tmp_path, min_track_frames=7) / "segment.json")
    assert seg["pedestrians"] == ["ped_00", "ped_01"]
    assert "ped_02" in seg["dropped_pedestrians"]
    with pytest.raises(InputError, match="no pedestrian 'ped_02'"):
        _run(log.root, tmp_path, pedestrian="ped_02", min_track_frames=7)


def test_nan_box_fails_only_that_pedestrian(tmp_path):
    root = tmp_path / "log"
    write_test_log(root, segment=SEG, n_frames=6, n_pedestrians=2)
    path = root / "lidar_box" / f"{SEG}.parquet"
    table = pq.read_table(path)
    col = "[LiDARBoxComponent].box.center.x"
    ids = table.column("key.laser_object_id").to_pylist()
    xs = table.column(col).to_pylist()
    xs[ids.index("ped_01")] = float("nan")
    table = table.set_column(table.schema.get_field_index(col), col, pa.array(xs, pa.float64()))
    pq.write_table(table, path)
    out = _run(root, tmp_path / "run")
    seg = read_json(out / "segment.json")
    assert seg["pedestrians"] == ["ped_00", "ped_01"]
    assert "ped_01" in seg["pedestrian_errors"]
    with pytest.raises(InputError, match=r"lidar_box/seg_ingest.parquet: pedestrian ped_01: non-finite"):
        _run(root, tmp_path / "run", pedestrian="ped_01")
    _run(root, tmp_path / "run", pedestrian="ped_00")
    assert read_json(out / "ped_00" / "track.json")["frames"] == 6
    assert not (out / "ped_01").exists() or not (out / "ped_01" / "track.json").exists()


def test_same_input_gives_byte_identical_artefacts(ingested, tmp_path):
    log, out = ingested
    again = _run(log.root, tmp_path, origin_shift="first_pose")
    for f in sorted(out.iterdir()):
        if f.is_file():
            assert (again / f.name).read_bytes() == f.read_bytes(), f.name
