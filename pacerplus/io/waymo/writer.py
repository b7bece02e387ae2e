"""Write Waymo v2 component files (``<root>/<component>/<segment>.parquet``) with the official schema.

Usage (rows are added in frame order; images are flushed as row groups, never all held)::

    with SegmentWriter(root, "my_segment") as w:
        w.add("camera_calibration", camera_calibration_row(1, intrinsic, extrinsic, 1920, 1280))
        w.add("vehicle_pose", vehicle_pose_row(ts, world_from_vehicle))
        w.add("camera_image", camera_image_row(ts, 1, jpeg_bytes, world_from_vehicle))
        w.add("lidar", lidar_row(ts, 1, range_image))
        ...

A row is a dict from column name to value. Names may be full (``key.laser_name``,
``[LiDARBoxComponent].box.center.x``) or short value paths (``box.center.x``), which get the
component's ``[ClassName].`` prefix; ``key.segment_context_name`` is filled in. Columns left out are
null. Each file is written to a temporary name and renamed on `close` (nothing is left on error).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pacerplus.io.waymo.schema import (
    COMPONENTS,
    LASER_OBJECT,
    SEGMENT,
    TIMESTAMP,
    ComponentSpec,
    component,
)

# Rows per Parquet row group: small for the heavy per-frame components so a reader can stream.
ROWS_PER_GROUP = {"camera_image": 5, "lidar": 5, "lidar_pose": 5}
DEFAULT_ROWS_PER_GROUP = 50_000


def _full_name(spec: ComponentSpec, name: str) -> str:
    return name if name.startswith(("key.", "[")) else spec.col(name)


class _ComponentFile:
    def __init__(self, spec: ComponentSpec, path: Path, rows_per_group: int) -> None:
        self.spec = spec
        self.path = path
        self.tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        self.rows_per_group = rows_per_group
        self.buffer: list[dict[str, Any]] = []
        self.writer: pq.ParquetWriter | None = None
        self.names = {c.name for c in spec.columns}

    def add(self, row: dict[str, Any]) -> None:
        unknown = set(row) - self.names
        if unknown:
            raise KeyError(f"{self.spec.folder}: unknown column(s) {sorted(unknown)}")
        self.buffer.append(row)
        if len(self.buffer) >= self.rows_per_group:
            self.flush()

    def flush(self) -> None:
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            # Dictionary encoding and statistics only on the key columns: on range images and
            # JPEG bytes they cost ~20x the write time for nothing.
            keys = list(self.spec.keys)
            strings = [k for k in keys if self.spec.schema.field(k).type == pa.string()]
            self.writer = pq.ParquetWriter(self.tmp, self.spec.schema, compression="snappy",
                                           use_dictionary=strings, write_statistics=keys)
        if self.buffer:
            self.writer.write_table(rows_to_table(self.spec, self.buffer))
            self.buffer = []

    def close(self) -> None:
        self.flush()
        assert self.writer is not None
        self.writer.close()
        os.replace(self.tmp, self.path)

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.close()
        self.tmp.unlink(missing_ok=True)


def rows_to_table(spec: ComponentSpec, rows: Sequence[dict[str, Any]]) -> pa.Table:
    """An Arrow table with exactly the component's schema from row dicts (full or short column names)."""
    rows = [{_full_name(spec, k): v for k, v in r.items()} for r in rows]
    arrays = []
    for col in spec.columns:
        raw = [r.get(col.name) for r in rows]
        if pa.types.is_list(col.type) and any(isinstance(v, np.ndarray) for v in raw):
            arrays.append(_list_array(raw, col.type))
        else:
            arrays.append(pa.array([_to_py(v) for v in raw], type=col.type))
    return pa.Table.from_arrays(arrays, schema=spec.schema)


def _list_array(values: list[Any], type: pa.ListType) -> pa.Array:
    """A list column from numpy arrays without going through Python lists (range images are large)."""
    dtype = type.value_type.to_pandas_dtype()
    parts = [np.asarray(v, dtype=dtype).reshape(-1) if v is not None else np.zeros(0, dtype) for v in values]
    offsets = np.zeros(len(parts) + 1, dtype=np.int32)
    np.cumsum([p.size for p in parts], out=offsets[1:])
    mask = pa.array([v is None for v in values])
    flat = np.concatenate(parts) if parts else np.zeros(0, dtype)
    return pa.ListArray.from_arrays(pa.array(offsets), pa.array(flat, type=type.value_type), type=type, mask=mask)


def _to_py(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.reshape(-1).tolist()
    if isinstance(value, np.generic):
        return value.item()
    return value


class SegmentWriter:
    """Writes the components of one segment under `root`; a context manager."""

    def __init__(self, root: str | Path, segment: str, rows_per_group: dict[str, int] | None = None) -> None:
        self.root = Path(root)
        self.segment = segment
        self._rows_per_group = {**ROWS_PER_GROUP, **(rows_per_group or {})}
        self._files: dict[str, _ComponentFile] = {}

    def _file(self, folder: str) -> _ComponentFile:
        if folder not in self._files:
            spec = component(folder)
            path = self.root / folder / f"{self.segment}.parquet"
            self._files[folder] = _ComponentFile(
                spec, path, self._rows_per_group.get(folder, DEFAULT_ROWS_PER_GROUP)
            )
        return self._files[folder]

    def declare(self, folder: str) -> None:
        """Make sure `folder`'s file is written, even with no rows."""
        self._file(folder)

    def add(self, folder: str, row: dict[str, Any]) -> None:
        f = self._file(folder)
        full = {_full_name(f.spec, k): v for k, v in row.items()}
        full.setdefault(SEGMENT, self.segment)
        f.add(full)

    def add_rows(self, folder: str, rows: Iterable[dict[str, Any]]) -> None:
        for row in rows:
            self.add(folder, row)

    def close(self) -> list[Path]:
        paths = []
        for f in self._files.values():
            f.close()
            paths.append(f.path)
        self._files = {}
        return paths

    def abort(self) -> None:
        for f in self._files.values():
            f.abort()
        self._files = {}

    def __enter__(self) -> SegmentWriter:
        return self

    def __exit__(self, exc_type: type | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_component(root: str | Path, segment: str, folder: str, rows: Iterable[dict[str, Any]]) -> Path:
    """Write one component file in one go."""
    with SegmentWriter(root, segment) as w:
        w.declare(folder)
        w.add_rows(folder, rows)
    return Path(root) / folder / f"{segment}.parquet"


# ---- row builders: numpy in, row dicts out -------------------------------------------------------

def _flat16(m: np.ndarray) -> list[float]:
    m = np.asarray(m, dtype=np.float64)
    if m.shape != (4, 4) and m.shape != (16,):
        raise ValueError(f"expected a 4x4 transform, got shape {m.shape}")
    return m.reshape(16).tolist()


def _xyz(prefix: str, v: Sequence[float] | np.ndarray | None, axes: str = "xyz") -> dict[str, Any]:
    if v is None:
        return {}
    return {f"{prefix}.{a}": float(x) for a, x in zip(axes, np.asarray(v, dtype=np.float64).reshape(-1))}


def vehicle_pose_row(timestamp_micros: int, world_from_vehicle: np.ndarray) -> dict[str, Any]:
    return {TIMESTAMP: int(timestamp_micros), "world_from_vehicle.transform": _flat16(world_from_vehicle)}


def camera_calibration_row(
    camera_name: int, intrinsic: Sequence[float], extrinsic: np.ndarray, width: int, height: int,
    rolling_shutter_direction: int = 5,
) -> dict[str, Any]:
    """`intrinsic` = [f_u, f_v, c_u, c_v, k1, k2, p1, p2, k3]; `extrinsic` = vehicle_from_camera."""
    keys = ("f_u", "f_v", "c_u", "c_v", "k1", "k2", "p1", "p2", "k3")
    if len(intrinsic) != 9:
        raise ValueError(f"intrinsic needs 9 values {keys}, got {len(intrinsic)}")
    row = {"key.camera_name": int(camera_name)}
    row |= {f"intrinsic.{k}": float(v) for k, v in zip(keys, intrinsic)}
    row |= {"extrinsic.transform": _flat16(extrinsic), "width": int(width), "height": int(height),
            "rolling_shutter_direction": int(rolling_shutter_direction)}
    return row


def camera_image_row(
    timestamp_micros: int, camera_name: int, jpeg: bytes, world_from_vehicle: np.ndarray,
    pose_timestamp: float | None = None, linear_velocity: Sequence[float] = (0.0, 0.0, 0.0),
    angular_velocity: Sequence[float] = (0.0, 0.0, 0.0),
) -> dict[str, Any]:
    t = timestamp_micros * 1e-6 if pose_timestamp is None else pose_timestamp
    return {
        TIMESTAMP: int(timestamp_micros), "key.camera_name": int(camera_name), "image": bytes(jpeg),
        "pose.transform": _flat16(world_from_vehicle), "pose_timestamp": float(t),
        **_xyz("velocity.linear_velocity", linear_velocity), **_xyz("velocity.angular_velocity", angular_velocity),
        "rolling_shutter_params.shutter": 0.0, "rolling_shutter_params.camera_trigger_time": float(t),
        "rolling_shutter_params.camera_readout_done_time": float(t),
    }


def _range_image_cols(prefix: str, image: np.ndarray | None) -> dict[str, Any]:
    if image is None:
        return {}
    img = np.asarray(image, dtype=np.float32)
    if img.ndim != 3:
        raise ValueError(f"{prefix}: range image must be [H, W, C], got shape {img.shape}")
    return {f"{prefix}.values": img.reshape(-1), f"{prefix}.shape": list(img.shape)}


def lidar_row(
    timestamp_micros: int, laser_name: int, return1: np.ndarray, return2: np.ndarray | None = None
) -> dict[str, Any]:
    """Range images [H, W, 4] (range, intensity, elongation, no-label-zone)."""
    return {TIMESTAMP: int(timestamp_micros), "key.laser_name": int(laser_name),
            **_range_image_cols("range_image_return1", return1), **_range_image_cols("range_image_return2", return2)}


def lidar_pose_row(timestamp_micros: int, laser_name: int, pixel_pose: np.ndarray) -> dict[str, Any]:
    """Per-pixel pose [H, W, 6] (roll, pitch, yaw, x, y, z)."""
    return {TIMESTAMP: int(timestamp_micros), "key.laser_name": int(laser_name),
            **_range_image_cols("range_image_return1", pixel_pose)}


def lidar_calibration_row(
    laser_name: int, extrinsic: np.ndarray, inclination_min: float, inclination_max: float,
    inclination_values: Sequence[float] | np.ndarray | None = None,
) -> dict[str, Any]:
    row = {"key.laser_name": int(laser_name), "extrinsic.transform": _flat16(extrinsic),
           "beam_inclination.min": float(inclination_min), "beam_inclination.max": float(inclination_max)}
    if inclination_values is not None:
        row["beam_inclination.values"] = np.asarray(inclination_values, dtype=np.float64).tolist()
    return row


def lidar_box_row(
    timestamp_micros: int, laser_object_id: str, center: Sequence[float], size: Sequence[float], heading: float,
    type: int, speed: Sequence[float] | None = None, acceleration: Sequence[float] | None = None,
    num_lidar_points: int = 0, num_top_lidar_points: int | None = None,
) -> dict[str, Any]:
    """A 3D box in the frame's vehicle frame (size = length, width, height)."""
    return {
        TIMESTAMP: int(timestamp_micros), LASER_OBJECT: str(laser_object_id),
        **_xyz("box.center", center), **_xyz("box.size", size), "box.heading": float(heading), "type": int(type),
        "num_lidar_points_in_box": int(num_lidar_points),
        "num_top_lidar_points_in_box": int(num_lidar_points if num_top_lidar_points is None else num_top_lidar_points),
        **_xyz("speed", speed), **_xyz("acceleration", acceleration),
    }


def camera_box_row(
    timestamp_micros: int, camera_name: int, camera_object_id: str, center_uv: Sequence[float],
    size_uv: Sequence[float], type: int,
) -> dict[str, Any]:
    return {TIMESTAMP: int(timestamp_micros), "key.camera_name": int(camera_name),
            "key.camera_object_id": str(camera_object_id),
            **_xyz("box.center", center_uv, "xy"), **_xyz("box.size", size_uv, "xy"), "type": int(type)}


def association_row(timestamp_micros: int, camera_name: int, camera_object_id: str, laser_object_id: str) -> dict[str, Any]:
    return {TIMESTAMP: int(timestamp_micros), "key.camera_name": int(camera_name),
            "key.camera_object_id": str(camera_object_id), LASER_OBJECT: str(laser_object_id)}


def camera_hkp_row(
    timestamp_micros: int, camera_name: int, camera_object_id: str, types: Sequence[int],
    uv: np.ndarray, occluded: Sequence[bool], xyz_camera: np.ndarray | None = None,
    occluded_3d: Sequence[bool] | None = None,
) -> dict[str, Any]:
    """Keypoints of one camera object: types [K], uv [K, 2] px, occluded [K], optional xyz [K, 3] (camera frame)."""
    p = "camera_keypoints[*]"
    uv = np.asarray(uv, dtype=np.float64).reshape(-1, 2)
    row = {TIMESTAMP: int(timestamp_micros), "key.camera_name": int(camera_name),
           "key.camera_object_id": str(camera_object_id), f"{p}.type": [int(t) for t in types],
           f"{p}.keypoint_2d.location_px.x": uv[:, 0].tolist(), f"{p}.keypoint_2d.location_px.y": uv[:, 1].tolist(),
           f"{p}.keypoint_2d.visibility.is_occluded": [bool(o) for o in occluded]}
    if xyz_camera is not None:
        xyz = np.asarray(xyz_camera, dtype=np.float64).reshape(-1, 3)
        row |= {f"{p}.keypoint_3d.location_m.{a}": xyz[:, i].tolist() for i, a in enumerate("xyz")}
        occ = occluded if occluded_3d is None else occluded_3d
        row[f"{p}.keypoint_3d.visibility.is_occluded"] = [bool(o) for o in occ]
    return row


def lidar_hkp_row(
    timestamp_micros: int, laser_object_id: str, types: Sequence[int], xyz_vehicle: np.ndarray,
    occluded: Sequence[bool],
) -> dict[str, Any]:
    """3D keypoints of one laser object in the vehicle frame: types [K], xyz [K, 3], occluded [K]."""
    p = "lidar_keypoints[*]"
    xyz = np.asarray(xyz_vehicle, dtype=np.float64).reshape(-1, 3)
    return {TIMESTAMP: int(timestamp_micros), LASER_OBJECT: str(laser_object_id), f"{p}.type": [int(t) for t in types],
            **{f"{p}.keypoint_3d.location_m.{a}": xyz[:, i].tolist() for i, a in enumerate("xyz")},
            f"{p}.keypoint_3d.visibility.is_occluded": [bool(o) for o in occluded]}


__all__ = [
    "COMPONENTS", "SegmentWriter", "write_component", "rows_to_table", "vehicle_pose_row", "camera_calibration_row",
    "camera_image_row", "lidar_row", "lidar_pose_row", "lidar_calibration_row", "lidar_box_row", "camera_box_row",
    "association_row", "camera_hkp_row", "lidar_hkp_row",
]
