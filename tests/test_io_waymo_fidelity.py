"""Waymo v2 fidelity against an independent fixture: tests/data/waymo_v2_columns.json, written by hand
from the official component definitions (waymo-research/waymo-open-dataset,
src/waymo_open_dataset/v2/perception/*.py and v2/column_types.py), pins every column name and type of
every component pacerplus reads or writes; and the per-pixel LiDAR pose (lidar.PoseRangeImage: roll,
pitch, yaw as 3-2-1 Euler angles, world_from_vehicle) against a hand computation."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo.schema import CAMERA_NAMES, COMPONENTS, KEYPOINT_TYPES, LASER_NAMES, TYPE_PEDESTRIAN
from pacerplus.io.waymo.testing import write_test_log

OFFICIAL = json.loads((Path(__file__).parent / "data" / "waymo_v2_columns.json").read_text())
FOLDERS = sorted(k for k in OFFICIAL if not k.startswith("_"))


def test_the_fixture_covers_every_component_pacerplus_knows() -> None:
    assert sorted(COMPONENTS) == FOLDERS
    assert sum(len(OFFICIAL[f]) for f in FOLDERS) == 108


@pytest.mark.parametrize("folder", FOLDERS)
def test_schema_table_has_the_official_names_types_and_order(folder: str) -> None:
    schema = COMPONENTS[folder].schema
    assert schema.names == list(OFFICIAL[folder])
    assert {n: str(t) for n, t in zip(schema.names, schema.types)} == OFFICIAL[folder]


def test_written_log_files_carry_the_official_columns(tmp_path: Path) -> None:
    """The writer (what the synthetic generator and the test logs use) writes exactly the official schema."""
    write_test_log(tmp_path, n_frames=2, lidar_pose=True, keypoints=True, camera_labels=True)
    written = sorted(p.parent.name for p in tmp_path.glob("*/*.parquet"))
    assert set(written) >= {"camera_image", "camera_calibration", "lidar", "lidar_calibration", "lidar_box", "vehicle_pose",
                            "lidar_pose", "camera_box", "camera_hkp", "lidar_hkp"}
    for folder in written:
        schema = pq.read_schema(next((tmp_path / folder).glob("*.parquet")))
        # Parquet names a list's child "element" where Arrow says "item": the type is the same
        got = {n: str(t).replace("<element: ", "<item: ") for n, t in zip(schema.names, schema.types)}
        assert got == OFFICIAL[folder], folder


def test_enum_values_are_the_official_ones() -> None:
    enums = OFFICIAL["_enums"]
    assert {str(k): v for k, v in CAMERA_NAMES.items()} == enums["CameraName"]
    assert {str(k): v for k, v in LASER_NAMES.items()} == enums["LaserName"]
    assert enums["BoxType"][str(TYPE_PEDESTRIAN)] == "TYPE_PEDESTRIAN"
    official_kp = {k: v.removeprefix("KEYPOINT_TYPE_") for k, v in enums["KeypointType"].items()}
    assert {str(k): v for k, v in KEYPOINT_TYPES.items()} == official_kp


# -- per-pixel pose ---------------------------------------------------------------------------------

def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def test_pose_matrix_is_yaw_then_pitch_then_roll() -> None:
    """3-2-1: R = Rz(yaw) Ry(pitch) Rx(roll), written out by hand; each angle alone moves a known axis."""
    roll, pitch, yaw = 0.3, -0.2, 1.1
    got = ri.pose_matrices(np.array([[[roll, pitch, yaw, 4.0, -2.0, 0.5]]]))[0, 0]
    np.testing.assert_allclose(got[:3, :3], _rz(yaw) @ _ry(pitch) @ _rx(roll), atol=1e-12)
    np.testing.assert_allclose(got[:3, 3], [4.0, -2.0, 0.5])
    np.testing.assert_allclose(got[3], [0, 0, 0, 1])
    quarter = np.pi / 2
    axes = {0: ([0, 1, 0], [0, 0, 1]), 1: ([0, 0, 1], [1, 0, 0]), 2: ([1, 0, 0], [0, 1, 0])}  # roll: y->z, pitch: z->x, yaw: x->y
    for i, (src, dst) in axes.items():
        pose = np.zeros(6)
        pose[i] = quarter
        np.testing.assert_allclose(ri.pose_matrices(pose[None, None])[0, 0, :3, :3] @ src, dst, atol=1e-12)


def test_points_with_a_per_pixel_pose_match_a_hand_computation() -> None:
    """Every pixel its own roll, pitch and yaw (a rolling-shutter sweep): point = F^-1 (R_p v + t_p)."""
    H, W = 3, 8
    rng = np.random.default_rng(4)
    image = np.zeros((H, W, 4), np.float32)
    image[..., 0] = rng.uniform(2.0, 30.0, (H, W))
    extrinsic = np.eye(4)
    extrinsic[:3, :3] = _rz(0.4) @ _ry(0.02)
    extrinsic[:3, 3] = [1.2, 0.1, 1.9]
    incl = np.linspace(-0.3, 0.05, H)
    pose = np.zeros((H, W, 6))
    pose[..., 0] = np.linspace(-0.05, 0.05, W)[None]  # roll
    pose[..., 1] = np.linspace(0.04, -0.03, W)[None]  # pitch
    pose[..., 2] = 0.7 + np.linspace(0.0, 0.2, W)[None]  # yaw
    pose[..., 3:] = [100.0, -50.0, 3.0] + np.linspace(0.0, 1.0, W)[None, :, None] * [1.0, 0.5, 0.0]
    frame = np.eye(4)
    frame[:3, :3] = _rz(0.75) @ _ry(0.01) @ _rx(-0.02)
    frame[:3, 3] = [100.4, -49.8, 3.0]
    vehicle = ri.range_image_cartesian(image, extrinsic, incl)  # no pose: the vehicle frame at each pixel's time
    got = ri.range_image_cartesian(image, extrinsic, incl, pose, frame)
    inv = np.linalg.inv(frame)
    for h in range(H):
        for w in range(W):
            r, p, y = pose[h, w, :3]
            world = _rz(y) @ _ry(p) @ _rx(r) @ vehicle[h, w] + pose[h, w, 3:]
            np.testing.assert_allclose(got[h, w], inv[:3, :3] @ world + inv[:3, 3], atol=1e-9)
    # the per-pixel pose matters here: ignoring it would be decimetres off
    assert np.abs(got - vehicle).max() > 0.1
