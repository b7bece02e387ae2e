"""Waymo v2 schema, writer, streamed reader and range image conversion."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo import writer as w
from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds, list_segments
from pacerplus.io.waymo.schema import COMPONENTS, TIMESTAMP
from pacerplus.io.waymo.testing import write_test_log


def test_official_column_names_and_types():
    img = COMPONENTS["camera_image"].schema
    assert img.field("[CameraImageComponent].image").type == pa.binary()
    assert img.field("key.camera_name").type == pa.int8()
    assert img.field("[CameraImageComponent].pose.transform").type == pa.list_(pa.float64(), 16)
    assert img.field("[CameraImageComponent].velocity.linear_velocity.x").type == pa.float32()
    lidar = COMPONENTS["lidar"].schema
    assert lidar.field("[LiDARComponent].range_image_return1.values").type == pa.list_(pa.float32())
    assert lidar.field("[LiDARComponent].range_image_return1.shape").type == pa.list_(pa.int32(), 3)
    box = COMPONENTS["lidar_box"].schema
    assert box.names[:3] == ["key.segment_context_name", "key.frame_timestamp_micros", "key.laser_object_id"]
    assert box.field("[LiDARBoxComponent].type").type == pa.int8()
    hkp = COMPONENTS["camera_hkp"].schema
    assert hkp.field("[CameraHumanKeypointsComponent].camera_keypoints[*].type").type == pa.list_(pa.int8())
    assert hkp.field(
        "[CameraHumanKeypointsComponent].camera_keypoints[*].keypoint_2d.location_px.x").type == pa.list_(pa.float64())
    calib = COMPONENTS["camera_calibration"].schema
    assert calib.names[:2] == ["key.segment_context_name", "key.camera_name"]
    assert calib.field("[CameraCalibrationComponent].intrinsic.f_u").type == pa.float64()
    assert calib.field("[CameraCalibrationComponent].width").type == pa.int32()
    assoc = COMPONENTS["camera_to_lidar_box_association"].schema
    assert assoc.names[-1] == "key.laser_object_id"
    assert COMPONENTS["vehicle_pose"].schema.names[-1] == "[VehiclePoseComponent].world_from_vehicle.transform"


def test_write_read_round_trips_exactly(tmp_path):
    log = write_test_log(tmp_path, n_frames=6, n_pedestrians=2, lidar_pose=True, seed=3)
    reader = SegmentReader(tmp_path, log.segment)
    for folder, spec in COMPONENTS.items():
        path = tmp_path / folder / f"{log.segment}.parquet"
        assert path.exists(), folder
        raw = pq.read_table(path)
        assert raw.schema.remove_metadata() == spec.schema, folder
        back = reader.read(folder)
        # Re-writing what was read gives the same table again.
        again = w.rows_to_table(spec, back.to_pylist())
        assert again.equals(back), folder
    # Values survive exactly.
    box = reader.read("lidar_box").to_pylist()
    peds = [r for r in box if r["[LiDARBoxComponent].type"] == 2]
    assert len(peds) == 6 + 5
    poses = reader.read("vehicle_pose").column("[VehiclePoseComponent].world_from_vehicle.transform").to_pylist()
    np.testing.assert_array_equal(np.array(poses).reshape(-1, 4, 4), log.world_from_vehicle)


def test_rows_from_numpy_match_rows_from_lists():
    spec = COMPONENTS["lidar"]
    img = np.random.default_rng(0).random((4, 6, 4)).astype(np.float32)
    a = w.rows_to_table(spec, [w.lidar_row(1, 1, img), w.lidar_row(2, 1, img, img)])
    rows = a.to_pylist()
    b = w.rows_to_table(spec, rows)
    assert a.equals(b)
    assert rows[0]["[LiDARComponent].range_image_return2.values"] is None
    assert rows[1]["[LiDARComponent].range_image_return1.shape"] == [4, 6, 4]


def test_unknown_column_is_rejected(tmp_path):
    with pytest.raises(KeyError, match="unknown column"):
        with w.SegmentWriter(tmp_path, "s") as out:
            out.add("vehicle_pose", {"no_such.field": 1.0})
    assert not list(tmp_path.rglob("*.parquet"))  # nothing half-written


def test_frames_are_streamed_by_row_group(tmp_path):
    log = write_test_log(tmp_path, n_frames=7, cameras=(1, 2), n_pedestrians=1)
    reader = SegmentReader(tmp_path, log.segment)
    pf = reader.file("camera_image")
    assert pf.num_row_groups == 3  # 14 rows, 5 per group
    frames = list(reader.iter_frames("camera_image", ["key.camera_name", "[CameraImageComponent].image"]))
    assert [t for t, _ in frames] == log.timestamps.tolist()
    assert all(rows.num_rows == 2 for _, rows in frames)
    assert all(rows.column(TIMESTAMP).to_pylist() == [t, t] for t, rows in frames)


def test_segments_listed(tmp_path):
    write_test_log(tmp_path, segment="seg_b", n_frames=2)
    write_test_log(tmp_path, segment="seg_a", n_frames=2)
    assert list_segments(tmp_path) == ["seg_a", "seg_b"]


# ---- range images --------------------------------------------------------------------------------

def test_uniform_inclinations_at_row_centres():
    inc = ri.beam_inclinations(4, -0.4, 0.0)
    np.testing.assert_allclose(inc, [-0.35, -0.25, -0.15, -0.05])
    np.testing.assert_allclose(ri.row_inclinations(inc), [-0.05, -0.15, -0.25, -0.35])  # row 0 = top beam


def test_waymo_pixel_convention():
    h, w_ = 4, 8
    yaw = 0.2
    ext = np.eye(4)
    ext[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
    ext[:3, 3] = [1.0, 0.5, 2.0]
    inc = np.array([-0.3, -0.2, -0.1, 0.0])
    img = np.zeros((h, w_, 4), np.float32)
    img[0, 0, 0] = 10.0  # top row, first column
    img[3, 5, 0] = 5.0
    img[2, 2, 0] = -1.0  # negative range: not a point
    pts = ri.points_from_range_image(img, ext, inc)
    assert pts.shape == (2, 3)
    # Row 0 is the largest inclination (0.0); column 0 has sensor azimuth pi*(2*(W-0.5)/W - 1) - yaw.
    az0 = np.pi * (2 * (w_ - 0.5) / w_ - 1) - yaw
    p0 = ext[:3, :3] @ (10.0 * np.array([np.cos(az0), np.sin(az0), 0.0])) + ext[:3, 3]
    np.testing.assert_allclose(pts[0], p0, atol=1e-9)
    # Column 0 looks backwards in the vehicle frame (azimuth near +pi) whatever the yaw.
    d = pts[0] - ext[:3, 3]
    assert np.arctan2(d[1], d[0]) == pytest.approx(np.pi * (1 - 1 / w_))
    az5 = np.pi * (2 * (w_ - 5 - 0.5) / w_ - 1) - yaw
    inc3 = -0.3
    p1 = ext[:3, :3] @ (5.0 * np.array([np.cos(az5) * np.cos(inc3), np.sin(az5) * np.cos(inc3), np.sin(inc3)]))
    np.testing.assert_allclose(pts[1], p1 + ext[:3, 3], atol=1e-9)


def test_range_image_inverse_round_trip():
    rng = np.random.default_rng(1)
    h, w_ = 12, 60
    ext = np.eye(4)
    ext[:3, 3] = [1.2, -0.1, 1.9]
    ext[:2, :2] = [[np.cos(-0.7), -np.sin(-0.7)], [np.sin(-0.7), np.cos(-0.7)]]
    inc = np.sort(rng.uniform(-0.4, 0.05, h))
    img = np.zeros((h, w_, 4), np.float32)
    mask = rng.random((h, w_)) < 0.5
    img[..., 0][mask] = rng.uniform(2, 40, mask.sum()).astype(np.float32)
    pts = ri.points_from_range_image(img, ext, inc)
    rows, cols, rng_ = ri.pixel_of_points(pts, ext, inc, w_)
    r_idx, c_idx = np.nonzero(mask)
    np.testing.assert_array_equal(rows, r_idx)
    np.testing.assert_array_equal(cols, c_idx)
    back = ri.range_image_from_points(pts, ext, inc, h, w_)
    np.testing.assert_allclose(back[..., 0], img[..., 0], rtol=1e-6)
    # Casting along ray_directions reproduces the points exactly.
    dirs = ri.ray_directions(h, w_, ext, inc)
    np.testing.assert_allclose(ext[:3, 3] + dirs[mask] * img[..., 0][mask][:, None], pts, atol=1e-9)


def test_pixel_pose_equal_to_frame_pose_changes_nothing():
    h, w_ = 3, 10
    inc = np.linspace(-0.2, 0.0, h)
    img = np.ones((h, w_, 4), np.float32) * 7
    pose = np.eye(4)
    pose[:3, 3] = [10, 20, 1]
    pose[:2, :2] = [[0, -1], [1, 0]]  # yaw 90 deg
    pp = np.zeros((h, w_, 6), np.float32)
    pp[..., 2] = np.pi / 2
    pp[..., 3:] = pose[:3, 3]
    a = ri.points_from_range_image(img, np.eye(4), inc)
    b = ri.points_from_range_image(img, np.eye(4), inc, pixel_pose=pp, frame_pose=pose)
    np.testing.assert_allclose(a, b, atol=1e-5)
    pp[..., 3] += 1.0  # pixels fired 1 m further along world x = vehicle -y here
    c = ri.points_from_range_image(img, np.eye(4), inc, pixel_pose=pp, frame_pose=pose)
    np.testing.assert_allclose(c - a, np.tile([0.0, -1.0, 0.0], (len(a), 1)), atol=1e-5)


def test_lidar_points_lie_on_ground_in_world(tmp_path):
    log = write_test_log(tmp_path, n_frames=3, lidar_shape=(8, 60))
    reader = SegmentReader(tmp_path, log.segment)
    clouds = list(iter_point_clouds(reader, world=True))
    assert [t for t, _ in clouds] == log.timestamps.tolist()
    for (_, c), pose in zip(clouds, log.world_from_vehicle):
        pts = c[1]
        assert len(pts) > 100
        np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-4)
        assert np.linalg.norm(pts[:, :2] - pose[:2, 3], axis=1).max() < 61
