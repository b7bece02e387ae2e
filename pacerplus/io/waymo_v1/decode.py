"""Waymo v1 `Frame` messages -> v2 component rows (what the pipeline reads), every problem one InputError.

`SegmentDecoder` takes a file's frames in order: the first frame's context gives the segment name
and the calibrations, every frame gives its rows (`frame_rows`). What is carried over:

| v1 (dataset.proto / label.proto)                | v2 component                     |
|-------------------------------------------------|----------------------------------|
| `context.camera_calibrations`                   | camera_calibration               |
| `context.laser_calibrations` (TOP)              | lidar_calibration                |
| `pose`                                          | vehicle_pose                     |
| `images`                                        | camera_image                     |
| `lasers` TOP `ri_return1.range_image_compressed`| lidar (range_image_return1)      |
| TOP `ri_return1.range_image_pose_compressed`    | lidar_pose                       |
| `laser_labels` (box, metadata, ids)             | lidar_box                        |
| `laser_labels[].laser_keypoints`                | lidar_hkp                        |
| `camera_labels[].labels` (box)                  | camera_box                       |
| `camera_labels[].labels[].camera_keypoints`     | camera_hkp                       |
| `camera_labels[].labels[].association`          | camera_to_lidar_box_association  |

Other lasers, second returns, projected labels, segmentation and maps are not converted (the
pipeline reads none of them). A field absent from the message is null in v2; a keypoint of an
object missing a location is NaN and one missing its visibility is not occluded.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError

from pacerplus.core.errors import InputError
from pacerplus.io.waymo.schema import CAMERA_NAMES, LASER_NAMES, LASER_OBJECT, TIMESTAMP
from pacerplus.io.waymo_v1 import frame_pb2 as pb

TOP = 1  # LaserName.TOP: the laser whose range images are converted
Row = tuple[str, dict[str, Any]]  # (v2 component folder, row for SegmentWriter.add)


def parse_frame(data: bytes, where: str) -> pb.Frame:
    """A record's bytes as a Frame; InputError when they are not one."""
    frame = pb.Frame()
    try:
        frame.ParseFromString(data)
    except DecodeError as exc:
        raise InputError(f"{where}: not a Waymo v1 Frame message (protobuf: {exc})") from None
    if not frame.HasField("context") or not frame.context.name or not frame.HasField("timestamp_micros"):
        raise InputError(f"{where}: not a Waymo v1 Frame message (no context.name or timestamp_micros)")
    return frame


def matrix_from_compressed(blob: bytes, channels: int, what: str) -> np.ndarray:
    """zlib(MatrixFloat) -> float32 [H, W, channels]."""
    try:
        raw = zlib.decompress(blob)
    except zlib.error as exc:
        raise InputError(f"{what}: not zlib-compressed data ({exc})") from None
    m = pb.MatrixFloat()
    try:
        m.ParseFromString(raw)
    except DecodeError as exc:
        raise InputError(f"{what}: not a MatrixFloat message (protobuf: {exc})") from None
    dims = list(m.shape.dims)
    data = np.array(m.data, dtype=np.float32)
    if len(dims) != 3 or dims[2] != channels or min(dims) <= 0:
        raise InputError(f"{what}: shape {dims}, expected [H, W, {channels}]")
    if data.size != int(np.prod(dims)):
        raise InputError(f"{what}: holds {data.size} values, shape {dims} needs {int(np.prod(dims))}")
    return data.reshape(dims)


def _transform(t: pb.Transform, what: str) -> list[float]:
    values = list(t.transform)
    if len(values) != 16:
        raise InputError(f"{what}: transform has {len(values)} values, expected 16 (a 4x4 row-major matrix)")
    return values


def _opt(msg: Any, name: str) -> Any:
    """The field's value, or None when the message does not set it."""
    return getattr(msg, name) if msg.HasField(name) else None


def camera_calibration_rows(context: pb.Context, where: str) -> list[dict[str, Any]]:
    rows = []
    keys = ("f_u", "f_v", "c_u", "c_v", "k1", "k2", "p1", "p2", "k3")
    for c in context.camera_calibrations:
        what = f"{where}: camera calibration {CAMERA_NAMES.get(c.name, c.name)}"
        if len(c.intrinsic) != 9:
            raise InputError(f"{what}: {len(c.intrinsic)} intrinsic values, expected 9 {list(keys)}")
        if not c.HasField("extrinsic"):
            raise InputError(f"{what}: no extrinsic")
        row: dict[str, Any] = {"key.camera_name": c.name}
        row |= {f"intrinsic.{k}": v for k, v in zip(keys, c.intrinsic)}
        row |= {"extrinsic.transform": _transform(c.extrinsic, what), "width": _opt(c, "width"),
                "height": _opt(c, "height"), "rolling_shutter_direction": _opt(c, "rolling_shutter_direction")}
        rows.append(row)
    return rows


def lidar_calibration_row(context: pb.Context, where: str) -> dict[str, Any] | None:
    """The TOP laser's calibration row, None when the context has none."""
    for c in context.laser_calibrations:
        if c.name == TOP:
            what = f"{where}: laser calibration TOP"
            if not c.HasField("extrinsic"):
                raise InputError(f"{what}: no extrinsic")
            return {"key.laser_name": TOP, "extrinsic.transform": _transform(c.extrinsic, what),
                    "beam_inclination.min": _opt(c, "beam_inclination_min"),
                    "beam_inclination.max": _opt(c, "beam_inclination_max"),
                    "beam_inclination.values": list(c.beam_inclinations) or None}
    return None


def _xyz(prefix: str, msg: Any, names: tuple[str, ...], axes: str = "xyz") -> dict[str, Any]:
    return {f"{prefix}.{a}": _opt(msg, n) for a, n in zip(axes, names)}


def _box3d(box: pb.Label.Box) -> dict[str, Any]:
    return {**_xyz("box.center", box, ("center_x", "center_y", "center_z")),
            **_xyz("box.size", box, ("length", "width", "height")), "box.heading": _opt(box, "heading")}


def _keypoints3d(prefix: str, points: list[pb.Keypoint3d | None]) -> dict[str, Any]:
    """List columns of 3D keypoints (None where a keypoint has none: NaN, not occluded)."""
    if all(p is None for p in points):
        return {}
    out: dict[str, Any] = {}
    for a in "xyz":
        out[f"{prefix}.location_m.{a}"] = [
            getattr(p.location_m, a) if p is not None and p.location_m.HasField(a) else float("nan") for p in points]
    out[f"{prefix}.visibility.is_occluded"] = [bool(p is not None and p.visibility.is_occluded) for p in points]
    return out


@dataclass
class SegmentDecoder:
    """Decodes the frames of one segment (one v1 file), checking what the v2 layout needs."""

    source: str  # the file, for messages
    segment: str = ""
    has_lidar: bool | None = None  # decided by the first frame: TOP range images or no laser at all
    last_timestamp: int | None = None

    def context_rows(self, frame: pb.Frame, where: str) -> list[Row]:
        """Calibration rows from the first frame's context (fixes the segment and whether it has LiDAR)."""
        self.segment = frame.context.name
        cams = camera_calibration_rows(frame.context, where)
        if not cams:
            raise InputError(f"{where}: the first frame's context has no camera calibration")
        rows: list[Row] = [("camera_calibration", r) for r in cams]
        lasers = {las.name for las in frame.lasers}
        self.has_lidar = bool(lasers)
        if lasers and TOP not in lasers:
            names = ", ".join(LASER_NAMES.get(n, str(n)) for n in sorted(lasers))
            raise InputError(f"{where}: no TOP LiDAR in the frame (lasers: {names}); the pipeline reads the TOP range image")
        if self.has_lidar:
            calib = lidar_calibration_row(frame.context, where)
            if calib is None:
                raise InputError(f"{where}: the frame has a TOP range image but its context has no TOP laser calibration")
            rows.append(("lidar_calibration", calib))
        return rows

    def frame_rows(self, frame: pb.Frame, where: str) -> Iterator[Row]:
        """Every v2 row of one frame (the first frame must have gone through `context_rows`)."""
        if frame.context.name != self.segment:
            raise InputError(f"{where}: frame of segment '{frame.context.name}' in a file of segment '{self.segment}' "
                             f"(one segment per file)")
        ts = frame.timestamp_micros
        if self.last_timestamp is not None and ts <= self.last_timestamp:
            raise InputError(f"{where}: timestamp_micros {ts} not after the previous frame's {self.last_timestamp} "
                             f"(frames out of order or repeated)")
        self.last_timestamp = ts
        where = f"{where} (timestamp_micros {ts})"
        if not frame.HasField("pose"):
            raise InputError(f"{where}: no frame pose")
        yield "vehicle_pose", {TIMESTAMP: ts, "world_from_vehicle.transform": _transform(frame.pose, f"{where}: pose")}
        yield from self._images(frame, ts, where)
        yield from self._lidar(frame, ts, where)
        yield from self._laser_labels(frame, ts, where)
        yield from self._camera_labels(frame, ts, where)

    def _images(self, frame: pb.Frame, ts: int, where: str) -> Iterator[Row]:
        for im in frame.images:
            what = f"{where}: camera image {CAMERA_NAMES.get(im.name, im.name)}"
            if not im.HasField("pose"):
                raise InputError(f"{what}: no pose")
            v = im.velocity
            yield "camera_image", {
                TIMESTAMP: ts, "key.camera_name": im.name, "image": im.image if im.HasField("image") else None,
                "pose.transform": _transform(im.pose, what),
                **_xyz("velocity.linear_velocity", v, ("v_x", "v_y", "v_z")),
                **_xyz("velocity.angular_velocity", v, ("w_x", "w_y", "w_z")),
                "pose_timestamp": _opt(im, "pose_timestamp"), "rolling_shutter_params.shutter": _opt(im, "shutter"),
                "rolling_shutter_params.camera_trigger_time": _opt(im, "camera_trigger_time"),
                "rolling_shutter_params.camera_readout_done_time": _opt(im, "camera_readout_done_time"),
            }

    def _lidar(self, frame: pb.Frame, ts: int, where: str) -> Iterator[Row]:
        top = next((las for las in frame.lasers if las.name == TOP), None)
        if not self.has_lidar:
            if frame.lasers:
                raise InputError(f"{where}: LiDAR in this frame but none in the segment's first frame")
            return
        if top is None or not top.ri_return1.range_image_compressed:
            raise InputError(f"{where}: no TOP LiDAR range image (first return) in this frame")
        what = f"{where}: TOP range image"
        image = matrix_from_compressed(top.ri_return1.range_image_compressed, 4, what)
        yield "lidar", {TIMESTAMP: ts, "key.laser_name": TOP, "range_image_return1.values": image.reshape(-1),
                        "range_image_return1.shape": list(image.shape)}
        if top.ri_return1.range_image_pose_compressed:
            pose = matrix_from_compressed(top.ri_return1.range_image_pose_compressed, 6, f"{what} pose")
            if pose.shape[:2] != image.shape[:2]:
                raise InputError(f"{what} pose: shape {list(pose.shape)} does not match the range image's {list(image.shape)}")
            yield "lidar_pose", {TIMESTAMP: ts, "key.laser_name": TOP, "range_image_return1.values": pose.reshape(-1),
                                 "range_image_return1.shape": list(pose.shape)}

    def _laser_labels(self, frame: pb.Frame, ts: int, where: str) -> Iterator[Row]:
        for i, lab in enumerate(frame.laser_labels):
            if not lab.id:
                raise InputError(f"{where}: laser label {i} has no id")
            key = {TIMESTAMP: ts, LASER_OBJECT: lab.id}
            if lab.HasField("box"):
                md = lab.metadata
                yield "lidar_box", {
                    **key, **_box3d(lab.box), "type": _opt(lab, "type"),
                    "num_lidar_points_in_box": _opt(lab, "num_lidar_points_in_box"),
                    "num_top_lidar_points_in_box": _opt(lab, "num_top_lidar_points_in_box"),
                    **_xyz("speed", md, ("speed_x", "speed_y", "speed_z")),
                    **_xyz("acceleration", md, ("accel_x", "accel_y", "accel_z")),
                    "difficulty_level.detection": _opt(lab, "detection_difficulty_level"),
                    "difficulty_level.tracking": _opt(lab, "tracking_difficulty_level"),
                }
            if lab.HasField("laser_keypoints") and len(lab.laser_keypoints.keypoint):
                kps = lab.laser_keypoints.keypoint
                p = "lidar_keypoints[*]"
                yield "lidar_hkp", {**key, f"{p}.type": [k.type for k in kps],
                                    **_keypoints3d(f"{p}.keypoint_3d", [k.keypoint_3d for k in kps])}

    def _camera_labels(self, frame: pb.Frame, ts: int, where: str) -> Iterator[Row]:
        for cl in frame.camera_labels:
            for i, lab in enumerate(cl.labels):
                if not lab.id:
                    raise InputError(f"{where}: camera {CAMERA_NAMES.get(cl.name, cl.name)} label {i} has no id")
                key = {TIMESTAMP: ts, "key.camera_name": cl.name, "key.camera_object_id": lab.id}
                if lab.HasField("box"):
                    b = lab.box
                    yield "camera_box", {
                        **key, **_xyz("box.center", b, ("center_x", "center_y"), "xy"),
                        **_xyz("box.size", b, ("length", "width"), "xy"), "type": _opt(lab, "type"),
                        "difficulty_level.detection": _opt(lab, "detection_difficulty_level"),
                        "difficulty_level.tracking": _opt(lab, "tracking_difficulty_level"),
                    }
                if lab.HasField("camera_keypoints") and len(lab.camera_keypoints.keypoint):
                    yield "camera_hkp", {**key, **_camera_keypoints(lab.camera_keypoints.keypoint)}
                if lab.HasField("association") and lab.association.laser_object_id:
                    yield "camera_to_lidar_box_association", {**key, LASER_OBJECT: lab.association.laser_object_id}


def _camera_keypoints(kps: Any) -> dict[str, Any]:
    p = "camera_keypoints[*]"
    row: dict[str, Any] = {f"{p}.type": [k.type for k in kps]}
    if any(k.HasField("keypoint_2d") for k in kps):
        k2 = [k.keypoint_2d if k.HasField("keypoint_2d") else None for k in kps]
        for a in "xy":
            row[f"{p}.keypoint_2d.location_px.{a}"] = [
                getattr(k.location_px, a) if k is not None and k.location_px.HasField(a) else float("nan") for k in k2]
        row[f"{p}.keypoint_2d.visibility.is_occluded"] = [bool(k is not None and k.visibility.is_occluded) for k in k2]
    row |= _keypoints3d(f"{p}.keypoint_3d", [k.keypoint_3d if k.HasField("keypoint_3d") else None for k in kps])
    return row
