"""Waymo v1 TFRecord input: record framing and CRCs, the Frame definitions, decoding to v2 and the converter."""

from __future__ import annotations

import re
import struct
import zlib

import numpy as np
import pyarrow.parquet as pq
import pytest

from pacerplus.core.errors import InputError
from pacerplus.io.waymo.range_image import points_from_range_image
from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds, list_segments
from pacerplus.io.waymo.schema import COMPONENTS
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.io.waymo_v1 import frame_pb2 as pb
from pacerplus.io.waymo_v1.convert import convert, convert_file
from pacerplus.io.waymo_v1.detect import SOURCES_FILE, cached_v2_log, v1_inputs
from pacerplus.io.waymo_v1.encode import compress_matrix, write_v1_segment
from pacerplus.io.waymo_v1.tfrecord import encode_record, iter_records, masked_crc, write_records

SEG = "v1_segment_0000"

# A TFRecord written by TensorFlow (a TensorBoard event record: 24 data bytes), as quoted in
# tensorflow/python/summary/impl/event_file_loader_test.py.
TF_RECORD = (b'\x18\x00\x00\x00\x00\x00\x00\x00\xa3\x7fK"\t\x00\x00\xc0%\xddu'
             b'\xd5A\x1a\rbrain.Event:1\xec\xf32\x8d')


# ---- record framing ----------------------------------------------------------------------------

def test_framing_matches_tensorflow(tmp_path):
    path = tmp_path / "tf.tfrecord"
    path.write_bytes(TF_RECORD * 2)
    records = list(iter_records(path))
    assert [off for off, _ in records] == [0, 40]
    assert records[0][1] == TF_RECORD[12:-4] and len(records[0][1]) == 24
    assert encode_record(records[0][1]) == TF_RECORD
    assert masked_crc(struct.pack("<Q", 24)) == struct.unpack("<I", TF_RECORD[8:12])[0]


def test_records_round_trip_with_offsets(tmp_path):
    path = tmp_path / "r.tfrecord"
    data = [b"", b"a", bytes(range(256)) * 40]
    n = write_records(path, data)
    assert n == path.stat().st_size == sum(16 + len(d) for d in data)
    assert list(iter_records(path)) == [(0, b""), (16, b"a"), (33, data[2])]


@pytest.mark.parametrize("cut, expect", [
    (5, "record 1 at byte offset 33: truncated record header (5 of 12 bytes"),
    (12 + 100, "record 1 at byte offset 33: truncated record (100 of 10240 data bytes"),
    (12 + 10240 + 2, "record 1 at byte offset 33: truncated record (the data CRC is missing"),
])
def test_truncated_file(tmp_path, cut, expect):
    path = tmp_path / "t.tfrecord"
    write_records(path, [b"x" * 17, bytes(range(256)) * 40])
    path.write_bytes(path.read_bytes()[:33 + cut])
    it = iter_records(path)
    assert next(it) == (0, b"x" * 17)  # records before the damage are read
    with pytest.raises(InputError, match=re.escape(expect)):
        next(it)


def test_bad_crc_names_the_record_offset(tmp_path):
    path = tmp_path / "c.tfrecord"
    write_records(path, [b"first", b"second record", b"third"])
    raw = bytearray(path.read_bytes())
    raw[21 + 12 + 3] ^= 0x01  # a data byte of record 1 (record 0 is 16 + 5 bytes)
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match=r"record 1 at byte offset 21: bad CRC of the record data \(13 bytes\)"):
        list(iter_records(path))
    assert [d for _, d in iter_records(path, check_crc=False)][1] == b"secnnd record"
    raw = bytearray(path.read_bytes())
    raw[21 + 8] ^= 0x80  # record 1's length CRC
    path.write_bytes(bytes(raw))
    with pytest.raises(InputError, match="record 1 at byte offset 21: bad CRC of the record length"):
        list(iter_records(path))


# ---- the message definitions -------------------------------------------------------------------

# Field numbers of the public Waymo definitions (dataset.proto, label.proto, keypoint.proto,
# vector.proto): real v1 files parse only when these match.
PUBLIC_FIELDS = {
    "Frame": {"context": 1, "timestamp_micros": 2, "pose": 3, "images": 4, "lasers": 5, "laser_labels": 6,
              "camera_labels": 8},
    "Context": {"name": 1, "camera_calibrations": 2, "laser_calibrations": 3},
    "CameraCalibration": {"name": 1, "intrinsic": 2, "extrinsic": 3, "width": 4, "height": 5,
                          "rolling_shutter_direction": 6},
    "LaserCalibration": {"name": 1, "beam_inclinations": 2, "beam_inclination_min": 3, "beam_inclination_max": 4,
                         "extrinsic": 5},
    "CameraImage": {"name": 1, "image": 2, "pose": 3, "velocity": 4, "pose_timestamp": 5, "shutter": 6,
                    "camera_trigger_time": 7, "camera_readout_done_time": 8},
    "Velocity": {"v_x": 1, "v_y": 2, "v_z": 3, "w_x": 4, "w_y": 5, "w_z": 6},
    "Laser": {"name": 1, "ri_return1": 2, "ri_return2": 3},
    "RangeImage": {"range_image_compressed": 2, "range_image_pose_compressed": 4},
    "MatrixFloat": {"data": 1, "shape": 2}, "MatrixShape": {"dims": 1}, "Transform": {"transform": 1},
    "CameraLabels": {"name": 1, "labels": 2},
    "Label": {"box": 1, "metadata": 2, "type": 3, "id": 4, "detection_difficulty_level": 5,
              "tracking_difficulty_level": 6, "num_lidar_points_in_box": 7, "laser_keypoints": 8,
              "camera_keypoints": 9, "association": 10, "num_top_lidar_points_in_box": 13},
    "Label.Box": {"center_x": 1, "center_y": 2, "center_z": 3, "width": 4, "length": 5, "height": 6, "heading": 7},
    "Label.Metadata": {"speed_x": 1, "speed_y": 2, "accel_x": 3, "accel_y": 4, "speed_z": 5, "accel_z": 6},
    "Label.Association": {"laser_object_id": 1},
    "KeypointVisibility": {"is_occluded": 1}, "Keypoint2d": {"location_px": 1, "visibility": 2},
    "Keypoint3d": {"location_m": 1, "visibility": 2}, "CameraKeypoint": {"type": 1, "keypoint_2d": 2, "keypoint_3d": 3},
    "CameraKeypoints": {"keypoint": 1}, "LaserKeypoint": {"type": 1, "keypoint_3d": 2}, "LaserKeypoints": {"keypoint": 1},
    "Vector2d": {"x": 1, "y": 2}, "Vector3d": {"x": 1, "y": 2, "z": 3},
}


def test_field_numbers_are_the_public_ones():
    for name, fields in PUBLIC_FIELDS.items():
        desc = pb.DESCRIPTOR.message_types_by_name[name.split(".")[0]]
        for nested in name.split(".")[1:]:
            desc = desc.nested_types_by_name[nested]
        assert {f.name: f.number for f in desc.fields} == fields, name
    assert pb.MatrixFloat.DESCRIPTOR.fields_by_name["data"].is_packed


# ---- frames built by hand -> v2 ----------------------------------------------------------------

def _range_image(h: int = 8, w: int = 24, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    img = np.zeros((h, w, 4), np.float32)
    img[..., 0] = np.where(rng.random((h, w)) < 0.7, rng.uniform(2, 40, (h, w)), 0.0)
    img[..., 1] = rng.random((h, w))
    return img


def _frame(ts: int, segment: str = SEG, lasers: tuple[int, ...] = (1,), seed: int = 0) -> pb.Frame:
    """A frame with one camera, the TOP laser, one pedestrian (laser + camera labels, keypoints)."""
    f = pb.Frame(timestamp_micros=ts)
    f.context.name = segment
    cam = f.context.camera_calibrations.add(name=1, width=32, height=16, rolling_shutter_direction=2)
    cam.intrinsic.extend([20.0, 21.0, 16.0, 8.0, 0.01, 0.0, 0.0, 0.0, 0.0])
    cam.extrinsic.transform.extend(np.eye(4).ravel())
    las = f.context.laser_calibrations.add(name=1, beam_inclination_min=-0.3, beam_inclination_max=0.05)
    las.extrinsic.transform.extend([1, 0, 0, 1.2, 0, 1, 0, 0, 0, 0, 1, 2.0, 0, 0, 0, 1])
    pose = np.eye(4)
    pose[:3, 3] = (100.0 + ts * 1e-6, 5.0, 0.2)
    f.pose.transform.extend(pose.ravel())
    im = f.images.add(name=1, image=b"jpeg bytes %d" % ts, pose_timestamp=ts * 1e-6 + 0.01, shutter=0.002,
                      camera_trigger_time=ts * 1e-6, camera_readout_done_time=ts * 1e-6 + 0.03)
    im.pose.transform.extend(pose.ravel())
    im.velocity.v_x, im.velocity.w_z = 5.5, 0.125
    for name in lasers:
        laser = f.lasers.add(name=name)
        laser.ri_return1.range_image_compressed = compress_matrix(_range_image(seed=seed + name))
    lab = f.laser_labels.add(id="ped_A", type=2, num_lidar_points_in_box=31, detection_difficulty_level=1)
    lab.box.center_x, lab.box.center_y, lab.box.center_z = 9.0, -1.5, 0.9
    lab.box.length, lab.box.width, lab.box.height, lab.box.heading = 0.7, 0.5, 1.8, 0.25
    lab.metadata.speed_x, lab.metadata.accel_z = 1.25, -0.5
    for t, z, occ in ((1, 1.6, False), (10, 0.1, True)):
        kp = lab.laser_keypoints.keypoint.add(type=t)
        kp.keypoint_3d.location_m.x, kp.keypoint_3d.location_m.y, kp.keypoint_3d.location_m.z = 9.0, -1.5, z
        kp.keypoint_3d.visibility.is_occluded = occ
    car = f.laser_labels.add(id="car_1", type=1)
    car.box.center_x, car.box.length = 20.0, 4.5
    cl = f.camera_labels.add(name=1)
    cbox = cl.labels.add(id="cam_A", type=2)
    cbox.box.center_x, cbox.box.center_y, cbox.box.length, cbox.box.width = 12.0, 7.0, 4.0, 9.0
    cbox.association.laser_object_id = "ped_A"
    ckp = cbox.camera_keypoints.keypoint.add(type=5)
    ckp.keypoint_2d.location_px.x, ckp.keypoint_2d.location_px.y = 11.5, 3.25
    ckp.keypoint_2d.visibility.is_occluded = True
    cbox.camera_keypoints.keypoint.add(type=8).keypoint_2d.location_px.x = 12.5  # y missing: NaN
    return f


def _write(path, frames) -> None:
    write_records(path, [f.SerializeToString() for f in frames])


def _col(table, folder, name):
    return table.column(COMPONENTS[folder].col(name)).to_pylist()


def test_hand_built_frames_read_back_through_v2(tmp_path):
    frames = [_frame(1_000_000 + k * 100_000, seed=k) for k in range(3)]
    _write(tmp_path / "a.tfrecord", frames)
    done = convert_file(tmp_path / "a.tfrecord", tmp_path / "v2")
    assert (done.segment, done.frames, done.bytes_read) == (SEG, 3, (tmp_path / "a.tfrecord").stat().st_size)
    r = SegmentReader(tmp_path / "v2", SEG)
    assert r.timestamps().tolist() == [1_000_000, 1_100_000, 1_200_000]
    vp = r.read("vehicle_pose")
    assert _col(vp, "vehicle_pose", "world_from_vehicle.transform")[1][3] == pytest.approx(101.1)

    cal = r.read("camera_calibration")
    assert _col(cal, "camera_calibration", "intrinsic.f_v") == [21.0]
    assert _col(cal, "camera_calibration", "intrinsic.k1") == [0.01]
    assert (_col(cal, "camera_calibration", "width"), _col(cal, "camera_calibration", "height")) == ([32], [16])
    assert _col(cal, "camera_calibration", "rolling_shutter_direction") == [2]

    img = r.read("camera_image")
    assert _col(img, "camera_image", "image") == [b"jpeg bytes %d" % f.timestamp_micros for f in frames]
    assert _col(img, "camera_image", "velocity.linear_velocity.x") == [5.5] * 3
    assert _col(img, "camera_image", "velocity.angular_velocity.z") == [0.125] * 3
    assert _col(img, "camera_image", "velocity.linear_velocity.y") == [None] * 3  # unset in v1: null
    assert _col(img, "camera_image", "rolling_shutter_params.shutter") == [0.002] * 3

    boxes = r.read("lidar_box")
    assert boxes.column("key.laser_object_id").to_pylist() == ["ped_A", "car_1"] * 3
    ped = boxes.slice(0, 1)
    assert [_col(ped, "lidar_box", f"box.size.{a}")[0] for a in "xyz"] == [0.7, 0.5, 1.8]  # length, width, height
    assert [_col(ped, "lidar_box", f"box.center.{a}")[0] for a in "xyz"] == [9.0, -1.5, 0.9]
    assert _col(ped, "lidar_box", "box.heading") == [0.25] and _col(ped, "lidar_box", "type") == [2]
    assert _col(ped, "lidar_box", "num_lidar_points_in_box") == [31]
    assert _col(ped, "lidar_box", "num_top_lidar_points_in_box") == [None]
    assert _col(ped, "lidar_box", "difficulty_level.detection") == [1]
    assert (_col(ped, "lidar_box", "speed.x"), _col(ped, "lidar_box", "acceleration.z")) == ([1.25], [-0.5])

    hkp = r.read("lidar_hkp")
    assert hkp.column("key.laser_object_id").to_pylist() == ["ped_A"] * 3  # the car has no keypoints
    p = "lidar_keypoints[*]"
    assert _col(hkp, "lidar_hkp", f"{p}.type")[0] == [1, 10]
    assert _col(hkp, "lidar_hkp", f"{p}.keypoint_3d.location_m.z")[0] == [1.6, 0.1]
    assert _col(hkp, "lidar_hkp", f"{p}.keypoint_3d.visibility.is_occluded")[0] == [False, True]

    cbox = r.read("camera_box")
    assert cbox.column("key.camera_object_id").to_pylist() == ["cam_A"] * 3
    assert [_col(cbox, "camera_box", n)[0] for n in ("box.center.x", "box.center.y", "box.size.x", "box.size.y")] \
        == [12.0, 7.0, 4.0, 9.0]
    assoc = r.read("camera_to_lidar_box_association")
    assert assoc.column("key.laser_object_id").to_pylist() == ["ped_A"] * 3
    chkp = r.read("camera_hkp")
    c = "camera_keypoints[*]"
    assert _col(chkp, "camera_hkp", f"{c}.type")[0] == [5, 8]
    assert _col(chkp, "camera_hkp", f"{c}.keypoint_2d.location_px.x")[0] == [11.5, 12.5]
    y = _col(chkp, "camera_hkp", f"{c}.keypoint_2d.location_px.y")[0]
    assert y[0] == 3.25 and np.isnan(y[1])
    assert _col(chkp, "camera_hkp", f"{c}.keypoint_2d.visibility.is_occluded")[0] == [True, False]
    assert _col(chkp, "camera_hkp", f"{c}.keypoint_3d.location_m.x") == [None] * 3  # no 3D keypoints: null

    # The TOP range image: the same points as the v2 convention gives for the original image.
    incl = np.array([-0.3 + (i + 0.5) / 8 * 0.35 for i in range(8)])  # uniform min..max at row centres
    ext = np.array(frames[0].context.laser_calibrations[0].extrinsic.transform).reshape(4, 4)
    for k, (ts, clouds) in enumerate(iter_point_clouds(r)):
        assert ts == frames[k].timestamp_micros and list(clouds) == [1]
        expect = points_from_range_image(_range_image(seed=k + 1), ext, incl)
        np.testing.assert_array_equal(clouds[1], expect)
    assert not r.has("lidar_pose")


def test_top_pixel_pose_becomes_lidar_pose(tmp_path):
    frame = _frame(5_000_000)
    pixel_pose = np.zeros((8, 24, 6), np.float32)
    pixel_pose[..., 2], pixel_pose[..., 3] = 0.01, 105.0
    frame.lasers[0].ri_return1.range_image_pose_compressed = compress_matrix(pixel_pose)
    _write(tmp_path / "p.tfrecord", [frame])
    convert_file(tmp_path / "p.tfrecord", tmp_path / "v2")
    r = SegmentReader(tmp_path / "v2", SEG)
    (row,) = r.read("lidar_pose").to_pylist()
    spec = COMPONENTS["lidar_pose"]
    assert row[spec.col("range_image_return1.shape")] == [8, 24, 6]
    np.testing.assert_array_equal(np.array(row[spec.col("range_image_return1.values")], np.float32), pixel_pose.ravel())


def test_only_the_top_laser_is_converted(tmp_path):
    _write(tmp_path / "l.tfrecord", [_frame(1, lasers=(1, 2, 5))])
    convert_file(tmp_path / "l.tfrecord", tmp_path / "v2")
    r = SegmentReader(tmp_path / "v2", SEG)
    assert r.read("lidar").column("key.laser_name").to_pylist() == [1]
    assert r.read("lidar_calibration").column("key.laser_name").to_pylist() == [1]


def test_camera_only_v1(tmp_path):
    frame = _frame(1, lasers=())
    del frame.context.laser_calibrations[:]
    _write(tmp_path / "c.tfrecord", [frame, _frame(2, lasers=())])
    convert_file(tmp_path / "c.tfrecord", tmp_path / "v2")
    r = SegmentReader(tmp_path / "v2", SEG)
    assert not r.has_lidar and not r.has("lidar_calibration") and r.num_rows("camera_image") == 2


@pytest.mark.parametrize("damage, expect", [
    (lambda fs: fs[0].ClearField("lasers") or fs[0].lasers.add(name=2).ri_return1.__setattr__(
        "range_image_compressed", compress_matrix(_range_image())),
     "record 0 at byte offset 0: no TOP LiDAR in the frame \\(lasers: FRONT\\)"),
    (lambda fs: fs[2].ClearField("lasers"), "record 2 at byte offset \\d+ \\(timestamp_micros 3\\): no TOP LiDAR range image"),
    (lambda fs: fs[0].context.ClearField("laser_calibrations"), "context has no TOP laser calibration"),
    (lambda fs: fs[1].lasers[0].ri_return1.__setattr__("range_image_compressed", b"not zlib"),
     "record 1 .*TOP range image: not zlib-compressed data"),
    (lambda fs: fs[1].lasers[0].ri_return1.__setattr__("range_image_compressed", zlib.compress(b"\x0a\x08abc")),
     "record 1 .*TOP range image: not a MatrixFloat message"),
    (lambda fs: fs[1].context.__setattr__("name", "other"), "record 1 .*frame of segment 'other' in a file of segment"),
    (lambda fs: fs[2].__setattr__("timestamp_micros", 2), "record 2 .*timestamp_micros 2 not after the previous"),
    (lambda fs: fs[1].ClearField("pose"), "record 1 .*: no frame pose"),
    (lambda fs: fs[1].laser_labels[0].ClearField("id"), "record 1 .*: laser label 0 has no id"),
    (lambda fs: fs[0].context.camera_calibrations[0].intrinsic.pop(), "4 intrinsic values, expected 9|8 intrinsic"),
])
def test_bad_frames_are_one_line(tmp_path, damage, expect):
    frames = [_frame(k + 1) for k in range(3)]
    damage(frames)
    _write(tmp_path / "bad.tfrecord", frames)
    out = tmp_path / "v2"
    with pytest.raises(InputError, match=expect) as exc:
        convert_file(tmp_path / "bad.tfrecord", out)
    assert "\n" not in str(exc.value)
    leftovers = [p for p in out.rglob("*") if p.is_file()] if out.exists() else []
    assert leftovers == []  # nothing half-written (no component file, no temporary)


def test_not_a_frame(tmp_path):
    (tmp_path / "tf.tfrecord").write_bytes(TF_RECORD)  # a valid record, but a TensorBoard event
    with pytest.raises(InputError, match="record 0 at byte offset 0: not a Waymo v1 Frame message"):
        convert_file(tmp_path / "tf.tfrecord", tmp_path / "v2")
    write_records(tmp_path / "junk.tfrecord", [b"\xff\xff\xff"])
    with pytest.raises(InputError, match="not a Waymo v1 Frame message \\(protobuf"):
        convert_file(tmp_path / "junk.tfrecord", tmp_path / "v2")
    (tmp_path / "empty.tfrecord").write_bytes(b"")
    with pytest.raises(InputError, match="empty TFRecord file"):
        convert_file(tmp_path / "empty.tfrecord", tmp_path / "v2")


def test_corrupt_record_mid_file_leaves_an_earlier_conversion_whole(tmp_path):
    path = tmp_path / "s.tfrecord"
    _write(path, [_frame(k + 1) for k in range(8)])
    convert_file(path, tmp_path / "v2")
    before = {p: p.read_bytes() for p in (tmp_path / "v2").rglob("*.parquet")}
    raw = bytearray(path.read_bytes())
    offsets = [off for off, _ in iter_records(path)]
    raw[offsets[6] + 40] ^= 0xFF  # after the first row groups were written (5 frames a group)
    path.write_bytes(bytes(raw))
    for out in (tmp_path / "v2", tmp_path / "fresh"):
        with pytest.raises(InputError, match=f"record 6 at byte offset {offsets[6]}: bad CRC of the record data"):
            convert_file(path, out)
    assert {p: p.read_bytes() for p in (tmp_path / "v2").rglob("*") if p.is_file()} == before
    assert [p for p in (tmp_path / "fresh").rglob("*") if p.is_file()] == []


# ---- v2 -> v1 -> v2 ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def v2_log(tmp_path_factory):
    root = tmp_path_factory.mktemp("v2")
    write_test_log(root, segment=SEG, n_frames=12, n_pedestrians=2, cameras=(1, 2), lidar_pose=True)
    return root


def test_round_trip_v2_v1_v2_is_exact(v2_log, tmp_path):
    assert write_v1_segment(v2_log, SEG, tmp_path / "s.tfrecord") == 12
    convert([tmp_path / "s.tfrecord"], tmp_path / "back")
    a, b = SegmentReader(v2_log, SEG), SegmentReader(tmp_path / "back", SEG)
    for folder, spec in COMPONENTS.items():
        assert a.has(folder) == b.has(folder), folder
        if a.has(folder):  # v1 groups camera labels by camera: the same rows, per frame in another order
            keys = [(k, "ascending") for k in spec.keys]
            assert b.read(folder).sort_by(keys).equals(a.read(folder).sort_by(keys)), folder
    for (ta, ca), (tb, cb) in zip(iter_point_clouds(a, world=True), iter_point_clouds(b, world=True), strict=True):
        assert ta == tb and ca.keys() == cb.keys()
        np.testing.assert_array_equal(ca[1], cb[1])


def test_converter_streams_in_row_groups(v2_log, tmp_path):
    write_v1_segment(v2_log, SEG, tmp_path / "s.tfrecord")
    convert_file(tmp_path / "s.tfrecord", tmp_path / "back")
    assert pq.ParquetFile(tmp_path / "back" / "lidar" / f"{SEG}.parquet").num_row_groups == 3  # 12 frames, 5 a group
    assert pq.ParquetFile(tmp_path / "back" / "camera_image" / f"{SEG}.parquet").num_row_groups == 5  # 24 rows


# ---- folders, detection and the run cache -----------------------------------------------------

def test_detection(tmp_path):
    assert v1_inputs(tmp_path / "missing") is None
    assert v1_inputs(tmp_path) is None  # empty folder: a (bad) v2 log, reported by the v2 reader
    _write(tmp_path / "b.tfrecord", [_frame(1)])
    _write(tmp_path / "a.tfrecord", [_frame(1, segment="seg_a")])
    (tmp_path / "notes.txt").write_text("x")
    assert v1_inputs(tmp_path) == [tmp_path / "a.tfrecord", tmp_path / "b.tfrecord"]
    assert v1_inputs(tmp_path / "notes.txt") == [tmp_path / "notes.txt"]  # any file is read as TFRecord
    (tmp_path / "vehicle_pose").mkdir()
    with pytest.raises(InputError, match="holds both Waymo v1 files"):
        v1_inputs(tmp_path)


def test_two_files_of_one_segment_are_refused(tmp_path):
    _write(tmp_path / "a.tfrecord", [_frame(1)])
    _write(tmp_path / "b.tfrecord", [_frame(1)])
    with pytest.raises(InputError, match=f"b.tfrecord: segment '{SEG}' is also in .*a.tfrecord"):
        convert(v1_inputs(tmp_path), tmp_path / "v2")
    assert not (tmp_path / "v2").exists()


def test_cache_converts_once_and_follows_its_inputs(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    _write(src / "a.tfrecord", [_frame(k + 1, segment="seg_a") for k in range(2)])
    _write(src / "b.tfrecord", [_frame(k + 1, segment="seg_b") for k in range(2)])
    cache = tmp_path / "cache"
    seen: list = []
    cached_v2_log(src, cache, on_segment=seen.append)
    assert [getattr(s, "segment", s) for s in seen] == ["seg_a", "seg_b"] and not isinstance(seen[0], str)
    assert list_segments(cache) == ["seg_a", "seg_b"]
    mtimes = {p: p.stat().st_mtime_ns for p in cache.rglob("*.parquet")}

    seen.clear()
    cached_v2_log(src, cache, on_segment=seen.append)
    assert seen == ["seg_a", "seg_b"]  # names only: up to date, nothing converted
    assert {p: p.stat().st_mtime_ns for p in cache.rglob("*.parquet")} == mtimes

    _write(src / "b.tfrecord", [_frame(k + 1, segment="seg_b") for k in range(3)])  # changed
    (src / "a.tfrecord").unlink()  # no longer given
    seen.clear()
    cached_v2_log(src, cache, on_segment=seen.append)
    assert [getattr(s, "segment", s) for s in seen] == ["seg_b"] and not isinstance(seen[0], str)
    assert list_segments(cache) == ["seg_b"] and SegmentReader(cache, "seg_b").num_rows("vehicle_pose") == 3

    # A conversion cut short (its segment not recorded, a killed writer's temporary left) is redone.
    (cache / SOURCES_FILE).write_text('{"sources": {}}')
    stale = cache / "lidar" / ".seg_b.parquet.999999999.tmp"
    stale.write_bytes(b"partial")
    seen.clear()
    cached_v2_log(src, cache, on_segment=seen.append)
    assert not isinstance(seen[0], str) and not stale.exists()
