"""Waymo Open Dataset v2 (Parquet) component schemas: official column names and Arrow types.

A v2 log is laid out as ``<root>/<component>/<segment>.parquet``. Each component is a flat table:
key columns are named ``key.<field>``; value columns ``[ComponentName].field.subfield``, with
``[*]`` marking a repeated field whose leaves are lists (one element per repeated item).
The names and types here follow waymo_open_dataset/v2/perception/*.py (v2.0.x).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pyarrow as pa

F64 = pa.float64()
F32 = pa.float32()
I8 = pa.int8()
I32 = pa.int32()
I64 = pa.int64()
STR = pa.string()
TRANSFORM = pa.list_(F64, 16)  # row-major 4x4
RANGE_VALUES = pa.list_(F32)
RANGE_SHAPE = pa.list_(I32, 3)  # [H, W, C]

# Enum values (camera_image.CameraName, lidar.LaserName, box.BoxType).
CAMERA_NAMES: dict[int, str] = {1: "FRONT", 2: "FRONT_LEFT", 3: "FRONT_RIGHT", 4: "SIDE_LEFT", 5: "SIDE_RIGHT"}
LASER_NAMES: dict[int, str] = {1: "TOP", 2: "FRONT", 3: "SIDE_LEFT", 4: "SIDE_RIGHT", 5: "REAR"}
TYPE_UNKNOWN, TYPE_VEHICLE, TYPE_PEDESTRIAN, TYPE_SIGN, TYPE_CYCLIST = 0, 1, 2, 3, 4

# keypoints.KeypointType
KEYPOINT_TYPES: dict[int, str] = {
    1: "NOSE", 5: "LEFT_SHOULDER", 6: "LEFT_ELBOW", 7: "LEFT_WRIST", 8: "LEFT_HIP", 9: "LEFT_KNEE",
    10: "LEFT_ANKLE", 13: "RIGHT_SHOULDER", 14: "RIGHT_ELBOW", 15: "RIGHT_WRIST", 16: "RIGHT_HIP",
    17: "RIGHT_KNEE", 18: "RIGHT_ANKLE", 19: "FOREHEAD", 20: "HEAD_CENTER",
}

SEGMENT = "key.segment_context_name"
TIMESTAMP = "key.frame_timestamp_micros"
CAMERA = "key.camera_name"
LASER = "key.laser_name"
CAMERA_OBJECT = "key.camera_object_id"
LASER_OBJECT = "key.laser_object_id"

_KEY_TYPES = {SEGMENT: STR, TIMESTAMP: I64, CAMERA: I8, LASER: I8, CAMERA_OBJECT: STR, LASER_OBJECT: STR}


@dataclass(frozen=True)
class Column:
    name: str
    type: pa.DataType
    required: bool = True  # False for fields the official schema marks Optional


@dataclass(frozen=True)
class ComponentSpec:
    """One v2 component: its folder name, class name, key columns and value columns in order."""

    folder: str
    class_name: str
    keys: tuple[str, ...]
    values: tuple[Column, ...]
    optional: bool = False  # the component may be absent from a log
    per_frame: bool = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "per_frame", TIMESTAMP in self.keys)

    @property
    def columns(self) -> tuple[Column, ...]:
        return tuple(Column(k, _KEY_TYPES[k]) for k in self.keys) + self.values

    @property
    def schema(self) -> pa.Schema:
        return pa.schema([pa.field(c.name, c.type) for c in self.columns])

    @property
    def required_columns(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.columns if c.required)

    def col(self, path: str) -> str:
        """Full column name of a value path, e.g. col('box.center.x') -> '[LiDARBoxComponent].box.center.x'."""
        return f"[{self.class_name}].{path}"


def _cols(cls: str, spec: list[tuple[str, pa.DataType] | tuple[str, pa.DataType, bool]]) -> tuple[Column, ...]:
    return tuple(Column(f"[{cls}].{s[0]}", s[1], s[2] if len(s) > 2 else True) for s in spec)


def _vec(prefix: str, t: pa.DataType, axes: str = "xyz", required: bool = True) -> list:
    return [(f"{prefix}.{a}", t, required) for a in axes]


_CAMERA_FRAME = (SEGMENT, TIMESTAMP, CAMERA)
_LASER_FRAME = (SEGMENT, TIMESTAMP, LASER)
_CAMERA_LABEL = (SEGMENT, TIMESTAMP, CAMERA, CAMERA_OBJECT)
_LASER_LABEL = (SEGMENT, TIMESTAMP, LASER_OBJECT)


def _range_image(prefix: str, required: bool = True) -> list:
    return [(f"{prefix}.values", RANGE_VALUES, required), (f"{prefix}.shape", RANGE_SHAPE, required)]


def _keypoint3d(prefix: str, required: bool) -> list:
    lst = pa.list_(F64)
    return [
        *_vec(f"{prefix}.location_m", lst, required=required),
        (f"{prefix}.visibility.is_occluded", pa.list_(pa.bool_()), required),
    ]


COMPONENTS: dict[str, ComponentSpec] = {
    s.folder: s
    for s in (
        ComponentSpec(
            "camera_image", "CameraImageComponent", _CAMERA_FRAME,
            _cols("CameraImageComponent", [
                ("image", pa.binary()),
                ("pose.transform", TRANSFORM),
                *_vec("velocity.linear_velocity", F32),
                *_vec("velocity.angular_velocity", F64),
                ("pose_timestamp", F64),
                ("rolling_shutter_params.shutter", F64),
                ("rolling_shutter_params.camera_trigger_time", F64),
                ("rolling_shutter_params.camera_readout_done_time", F64),
            ]),
        ),
        ComponentSpec(
            "camera_calibration", "CameraCalibrationComponent", (SEGMENT, CAMERA),
            _cols("CameraCalibrationComponent", [
                *[(f"intrinsic.{k}", F64) for k in ("f_u", "f_v", "c_u", "c_v", "k1", "k2", "p1", "p2", "k3")],
                ("extrinsic.transform", TRANSFORM),
                ("width", I32),
                ("height", I32),
                ("rolling_shutter_direction", I8),
            ]),
        ),
        ComponentSpec(
            "camera_box", "CameraBoxComponent", _CAMERA_LABEL,
            _cols("CameraBoxComponent", [
                *_vec("box.center", F64, "xy"),
                *_vec("box.size", F64, "xy"),
                ("type", I8),
                ("difficulty_level.detection", I8, False),
                ("difficulty_level.tracking", I8, False),
            ]),
        ),
        ComponentSpec(
            "lidar", "LiDARComponent", _LASER_FRAME,
            _cols("LiDARComponent", [
                *_range_image("range_image_return1"),
                *_range_image("range_image_return2", required=False),
            ]),
            optional=True,  # camera-only exports have no LiDAR (SegmentReader.has_lidar)
        ),
        ComponentSpec(
            "lidar_calibration", "LiDARCalibrationComponent", (SEGMENT, LASER),
            _cols("LiDARCalibrationComponent", [
                ("extrinsic.transform", TRANSFORM),
                ("beam_inclination.min", F64),
                ("beam_inclination.max", F64),
                ("beam_inclination.values", pa.list_(F64), False),
            ]),
            optional=True,  # but required when `lidar` is there (SegmentReader checks it)
        ),
        ComponentSpec(
            "lidar_pose", "LiDARPoseComponent", _LASER_FRAME,
            _cols("LiDARPoseComponent", _range_image("range_image_return1")),
            optional=True,
        ),
        ComponentSpec(
            "lidar_box", "LiDARBoxComponent", _LASER_LABEL,
            _cols("LiDARBoxComponent", [
                *_vec("box.center", F64),
                *_vec("box.size", F64),
                ("box.heading", F64),
                ("type", I8),
                ("num_lidar_points_in_box", I64),
                ("num_top_lidar_points_in_box", I64),
                *_vec("speed", F64, required=False),
                *_vec("acceleration", F64, required=False),
                ("difficulty_level.detection", I8, False),
                ("difficulty_level.tracking", I8, False),
            ]),
        ),
        ComponentSpec(
            "vehicle_pose", "VehiclePoseComponent", (SEGMENT, TIMESTAMP),
            _cols("VehiclePoseComponent", [("world_from_vehicle.transform", TRANSFORM)]),
        ),
        ComponentSpec(
            "camera_hkp", "CameraHumanKeypointsComponent", _CAMERA_LABEL,
            _cols("CameraHumanKeypointsComponent", [
                ("camera_keypoints[*].type", pa.list_(I8)),
                *_vec("camera_keypoints[*].keypoint_2d.location_px", pa.list_(F64), "xy", required=False),
                ("camera_keypoints[*].keypoint_2d.visibility.is_occluded", pa.list_(pa.bool_()), False),
                *_keypoint3d("camera_keypoints[*].keypoint_3d", required=False),
            ]),
            optional=True,
        ),
        ComponentSpec(
            "lidar_hkp", "LiDARHumanKeypointsComponent", _LASER_LABEL,
            _cols("LiDARHumanKeypointsComponent", [
                ("lidar_keypoints[*].type", pa.list_(I8)),
                *_keypoint3d("lidar_keypoints[*].keypoint_3d", required=True),
            ]),
            optional=True,
        ),
        ComponentSpec(
            "camera_to_lidar_box_association", "CameraToLiDARBoxAssociationComponent",
            (*_CAMERA_LABEL, LASER_OBJECT), (), optional=True,
        ),
    )
}

REQUIRED_COMPONENTS: tuple[str, ...] = tuple(k for k, s in COMPONENTS.items() if not s.optional)


def component(folder: str) -> ComponentSpec:
    try:
        return COMPONENTS[folder]
    except KeyError:
        raise KeyError(f"unknown Waymo v2 component '{folder}' (known: {', '.join(COMPONENTS)})") from None


def types_compatible(found: pa.DataType, expected: pa.DataType) -> bool:
    """Whether a column read from a file can stand for the official type.

    Files written by other tools may use dictionary-encoded strings, large lists, or variable
    lists in place of fixed-size lists; the values are the same.
    """
    if found == expected:
        return True
    if pa.types.is_dictionary(found):
        return types_compatible(found.value_type, expected)
    if pa.types.is_large_string(found) and pa.types.is_string(expected):
        return True
    if pa.types.is_large_binary(found) and pa.types.is_binary(expected):
        return True
    found_list = pa.types.is_list(found) or pa.types.is_large_list(found) or pa.types.is_fixed_size_list(found)
    exp_list = pa.types.is_list(expected) or pa.types.is_fixed_size_list(expected)
    if found_list and exp_list:
        if pa.types.is_fixed_size_list(found) and pa.types.is_fixed_size_list(expected):
            if found.list_size != expected.list_size:
                return False
        return types_compatible(found.value_type, expected.value_type)
    return False
