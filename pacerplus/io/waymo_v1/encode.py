"""Write Waymo v1 TFRecord files from v2 logs: the inverse of `decode` (for tests and benchmarks).

`frames_from_v2(reader)` yields one `Frame` per vehicle_pose timestamp with every field `decode`
reads (all lasers and both returns of the v2 `lidar` component are written); null v2 values leave
the field unset. `write_v1_segment(v2_root, segment, path)` writes them as a TFRecord file,
streaming the images and range images a frame at a time.
"""

from __future__ import annotations

import zlib
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from pacerplus.io.waymo.reader import SegmentReader, range_image_at
from pacerplus.io.waymo.schema import CAMERA, COMPONENTS, LASER, LASER_OBJECT, TIMESTAMP
from pacerplus.io.waymo_v1 import frame_pb2 as pb
from pacerplus.io.waymo_v1.tfrecord import encode_record

ZLIB_LEVEL = 6


def compress_matrix(image: np.ndarray, level: int = ZLIB_LEVEL) -> bytes:
    """float [H, W, C] -> zlib(MatrixFloat), as v1 stores range images and their poses."""
    m = pb.MatrixFloat()
    m.data[:] = np.asarray(image, dtype=np.float32).reshape(-1).tolist()
    m.shape.dims.extend(int(d) for d in image.shape)
    return zlib.compress(m.SerializeToString(), level)


def _rows(table: pa.Table, folder: str) -> list[dict[str, Any]]:
    """Rows with short value names (`box.center.x`) and the key columns as they are."""
    prefix = f"[{COMPONENTS[folder].class_name}]."
    return [{k.removeprefix(prefix): v for k, v in r.items()} for r in table.to_pylist()]


def _set(msg: Any, **values: Any) -> None:
    for k, v in values.items():
        if v is not None:
            setattr(msg, k, v)


def _by_frame(rows: list[dict[str, Any]]) -> dict[int, list[dict[str, Any]]]:
    out: dict[int, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[r[TIMESTAMP]].append(r)
    return out


def _context(reader: SegmentReader) -> pb.Context:
    ctx = pb.Context(name=reader.segment)
    keys = ("f_u", "f_v", "c_u", "c_v", "k1", "k2", "p1", "p2", "k3")
    for r in _rows(reader.read("camera_calibration"), "camera_calibration"):
        c = ctx.camera_calibrations.add(name=r[CAMERA])
        c.intrinsic.extend(r[f"intrinsic.{k}"] for k in keys)
        c.extrinsic.transform.extend(r["extrinsic.transform"])
        _set(c, width=r["width"], height=r["height"], rolling_shutter_direction=r["rolling_shutter_direction"])
    if reader.has("lidar_calibration"):
        for r in _rows(reader.read("lidar_calibration"), "lidar_calibration"):
            c = ctx.laser_calibrations.add(name=r[LASER])
            c.extrinsic.transform.extend(r["extrinsic.transform"])
            c.beam_inclinations.extend(r["beam_inclination.values"] or [])
            _set(c, beam_inclination_min=r["beam_inclination.min"], beam_inclination_max=r["beam_inclination.max"])
    return ctx


def _streamed(reader: SegmentReader, folder: str) -> Iterator[tuple[int, pa.Table]]:
    if reader.has(folder):
        yield from reader.iter_frames(folder)


class _Cursor:
    """Walks a streamed component alongside the frame timestamps."""

    def __init__(self, frames: Iterator[tuple[int, pa.Table]]) -> None:
        self.frames = frames
        self.head = next(frames, None)

    def take(self, ts: int) -> pa.Table | None:
        while self.head is not None and self.head[0] < ts:
            self.head = next(self.frames, None)
        if self.head is not None and self.head[0] == ts:
            table, self.head = self.head[1], next(self.frames, None)
            return table
        return None


def _box(box: Any, r: dict[str, Any], axes: str = "xyz") -> None:
    names = {"x": "center_x", "y": "center_y", "z": "center_z"}
    sizes = {"x": "length", "y": "width", "z": "height"}
    for a in axes:
        _set(box, **{names[a]: r[f"box.center.{a}"], sizes[a]: r[f"box.size.{a}"]})


def _keypoint3d(kp: Any, r: dict[str, Any], prefix: str, i: int) -> None:
    if r.get(f"{prefix}.location_m.x") is None:
        return
    loc = kp.location_m
    for a in "xyz":
        value = r[f"{prefix}.location_m.{a}"][i]
        if value is not None and not np.isnan(value):
            setattr(loc, a, value)
    occluded = r.get(f"{prefix}.visibility.is_occluded")
    if occluded is not None:
        kp.visibility.is_occluded = bool(occluded[i])


def _laser_labels(frame: pb.Frame, boxes: list[dict], hkp: list[dict]) -> None:
    labels: dict[str, pb.Label] = {}

    def label(pid: str) -> pb.Label:
        if pid not in labels:
            labels[pid] = frame.laser_labels.add(id=pid)
        return labels[pid]

    for r in boxes:
        lab = label(r[LASER_OBJECT])
        _box(lab.box, r)
        _set(lab.box, heading=r["box.heading"])
        _set(lab, type=r["type"], num_lidar_points_in_box=r["num_lidar_points_in_box"],
             num_top_lidar_points_in_box=r["num_top_lidar_points_in_box"],
             detection_difficulty_level=r["difficulty_level.detection"],
             tracking_difficulty_level=r["difficulty_level.tracking"])
        if any(r[f"{k}.{a}"] is not None for k in ("speed", "acceleration") for a in "xyz"):
            _set(lab.metadata, speed_x=r["speed.x"], speed_y=r["speed.y"], speed_z=r["speed.z"],
                 accel_x=r["acceleration.x"], accel_y=r["acceleration.y"], accel_z=r["acceleration.z"])
    p = "lidar_keypoints[*]"
    for r in hkp:
        kps = label(r[LASER_OBJECT]).laser_keypoints
        for i, t in enumerate(r[f"{p}.type"]):
            kp = kps.keypoint.add(type=t)
            _keypoint3d(kp.keypoint_3d, r, f"{p}.keypoint_3d", i)


def _camera_labels(frame: pb.Frame, boxes: list[dict], hkp: list[dict], assoc: list[dict]) -> None:
    per_camera: dict[int, pb.CameraLabels] = {}
    labels: dict[tuple[int, str], pb.Label] = {}

    def label(r: dict) -> pb.Label:
        key = (r[CAMERA], r["key.camera_object_id"])
        if key not in labels:
            if key[0] not in per_camera:
                per_camera[key[0]] = frame.camera_labels.add(name=key[0])
            labels[key] = per_camera[key[0]].labels.add(id=key[1])
        return labels[key]

    for r in boxes:
        lab = label(r)
        _box(lab.box, r, "xy")
        _set(lab, type=r["type"], detection_difficulty_level=r["difficulty_level.detection"],
             tracking_difficulty_level=r["difficulty_level.tracking"])
    p = "camera_keypoints[*]"
    for r in hkp:
        kps = label(r).camera_keypoints
        for i, t in enumerate(r[f"{p}.type"]):
            kp = kps.keypoint.add(type=t)
            if r.get(f"{p}.keypoint_2d.location_px.x") is not None:
                for a in "xy":
                    value = r[f"{p}.keypoint_2d.location_px.{a}"][i]
                    if value is not None and not np.isnan(value):
                        setattr(kp.keypoint_2d.location_px, a, value)
                occ = r.get(f"{p}.keypoint_2d.visibility.is_occluded")
                if occ is not None:
                    kp.keypoint_2d.visibility.is_occluded = bool(occ[i])
            _keypoint3d(kp.keypoint_3d, r, f"{p}.keypoint_3d", i)
    for r in assoc:
        label(r).association.laser_object_id = r[LASER_OBJECT]


def _images(frame: pb.Frame, table: pa.Table | None) -> None:
    if table is None:
        return
    for r in _rows(table, "camera_image"):
        im = frame.images.add(name=r[CAMERA])
        _set(im, image=r["image"], pose_timestamp=r["pose_timestamp"], shutter=r["rolling_shutter_params.shutter"],
             camera_trigger_time=r["rolling_shutter_params.camera_trigger_time"],
             camera_readout_done_time=r["rolling_shutter_params.camera_readout_done_time"])
        im.pose.transform.extend(r["pose.transform"])
        lin, ang = "velocity.linear_velocity", "velocity.angular_velocity"
        if any(r[f"{k}.{a}"] is not None for k in (lin, ang) for a in "xyz"):
            _set(im.velocity, v_x=r[f"{lin}.x"], v_y=r[f"{lin}.y"], v_z=r[f"{lin}.z"],
                 w_x=r[f"{ang}.x"], w_y=r[f"{ang}.y"], w_z=r[f"{ang}.z"])


def _lasers(frame: pb.Frame, lidar: pa.Table | None, pose: pa.Table | None) -> None:
    if lidar is None:
        return
    spec = COMPONENTS["lidar"]
    poses = {}
    if pose is not None:
        pspec = COMPONENTS["lidar_pose"]
        poses = {las: i for i, las in enumerate(pose.column(LASER).to_pylist())}
    for i, las in enumerate(lidar.column(LASER).to_pylist()):
        laser = frame.lasers.add(name=las)
        for n, ri in ((1, laser.ri_return1), (2, laser.ri_return2)):
            image = range_image_at(lidar, i, spec.col(f"range_image_return{n}"))
            if image is not None:
                ri.range_image_compressed = compress_matrix(image)
        if las in poses:
            pixel_pose = range_image_at(pose, poses[las], pspec.col("range_image_return1"))
            if pixel_pose is not None:
                laser.ri_return1.range_image_pose_compressed = compress_matrix(pixel_pose)


def frames_from_v2(reader: SegmentReader) -> Iterator[pb.Frame]:
    """The segment's frames as v1 Frame messages, in timestamp order."""
    context = _context(reader)
    vp = _rows(reader.read("vehicle_pose"), "vehicle_pose")
    labels = {f: _by_frame(_rows(reader.read_or_empty(f), f)) for f in
              ("lidar_box", "lidar_hkp", "camera_box", "camera_hkp", "camera_to_lidar_box_association")}
    images, lidar, lidar_pose = (_Cursor(_streamed(reader, f)) for f in ("camera_image", "lidar", "lidar_pose"))
    for r in sorted(vp, key=lambda r: r[TIMESTAMP]):
        ts = r[TIMESTAMP]
        frame = pb.Frame(timestamp_micros=ts)
        frame.context.CopyFrom(context)
        frame.pose.transform.extend(r["world_from_vehicle.transform"])
        _images(frame, images.take(ts))
        _lasers(frame, lidar.take(ts), lidar_pose.take(ts))
        _laser_labels(frame, labels["lidar_box"].get(ts, []), labels["lidar_hkp"].get(ts, []))
        _camera_labels(frame, labels["camera_box"].get(ts, []), labels["camera_hkp"].get(ts, []),
                       labels["camera_to_lidar_box_association"].get(ts, []))
        yield frame


def write_v1_segment(v2_root: str | Path, segment: str, path: str | Path) -> int:
    """Write one v2 segment as a v1 TFRecord file; returns the number of frames."""
    reader = SegmentReader(v2_root, segment)
    n = 0
    with open(path, "wb") as f:
        for frame in frames_from_v2(reader):
            f.write(encode_record(frame.SerializeToString()))
            n += 1
    return n
