"""The shipped model on a rendered pedestrian: MuJoCo capsule humanoid, known camera, known joints."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pacerplus.core.config import load_config
from pacerplus.body.humanoid import build_humanoid_spec, joint_positions_from_state, standing_qpos
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.keypoints.facing import (
    detected_left_offset,
    expected_left_offset,
    mirror_index,
    needs_swap,
    project,
    swap_left_right,
)
from pacerplus.core.resources import job_threads
from pacerplus.core.settings import from_section
from pacerplus.stages.keypoints.predict import KeypointEstimator
from pacerplus.stages.keypoints.settings import KeypointsSettings

W, H, FOVY = 480, 640, 45.0
CAM_POS = np.array([4.0, 0.0, 1.0])
# The same camera in Waymo terms: looking along world -x (x forward), y left = world -y, z up.
VEHICLE_FROM_CAMERA = np.eye(4)
VEHICLE_FROM_CAMERA[:3, :3] = np.diag([-1.0, -1.0, 1.0])
VEHICLE_FROM_CAMERA[:3, 3] = CAM_POS
F_PX = (H / 2) / np.tan(np.deg2rad(FOVY) / 2)
INTRINSIC = np.array([F_PX, F_PX, W / 2, H / 2, 0, 0, 0, 0, 0])


def _estimator(config: dict) -> KeypointEstimator:
    return KeypointEstimator.from_settings(from_section(KeypointsSettings, config["keypoints"], "keypoints"),
                                           job_threads(config, "keypoints"))


def render_pedestrian(yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """RGB [H, W, 3] of a standing humanoid with heading `yaw`, and its 24 joints [24, 3] (world)."""
    spec = build_humanoid_spec()
    spec.worldbody.add_camera(name="cam", pos=CAM_POS.tolist(), xyaxes=[0, 1, 0, 0, 0, 1], fovy=FOVY)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = standing_qpos(yaw=yaw)
    mujoco.mj_forward(model, data)
    with mujoco.Renderer(model, H, W) as renderer:
        renderer.update_scene(data, "cam")
        rgb = renderer.render().copy()
    return rgb, joint_positions_from_state(model, data)


@pytest.fixture(scope="module")
def estimator() -> KeypointEstimator:
    return _estimator(load_config())


@pytest.mark.parametrize("yaw", [0.0, np.pi])  # facing the camera, and facing away
def test_blazepose_finds_the_rendered_joints_within_a_few_pixels(estimator: KeypointEstimator, yaw: float) -> None:
    rgb, joints = render_pedestrian(yaw)
    truth = project(joints, np.eye(4), VEHICLE_FROM_CAMERA, INTRINSIC)
    box = np.array([truth[:, 0].min() - 30, truth[:, 1].min() - 45, truth[:, 0].max() + 30, truth[:, 1].max() + 15])
    kp = estimator.predict(rgb, box[None], margin=0.25)
    names = estimator.model.landmark_names
    uv, conf, xyz = kp.landmarks_uv[0], kp.landmarks_conf[0], kp.landmarks3d[0]
    expected = expected_left_offset(joints[0], yaw, np.eye(4), VEHICLE_FROM_CAMERA, INTRINSIC)
    assert (expected > 0) == (yaw == 0.0)  # facing the camera: the person's left is on the image right
    if needs_swap(expected, detected_left_offset(uv, conf, names), box[2] - box[0]):
        uv, conf, xyz = swap_left_right(uv, conf, xyz, mirror_index(names))
    joints_uv = estimator.mapping.positions(uv)
    err = np.linalg.norm(joints_uv - truth, axis=-1)
    height = box[3] - box[1]
    assert np.median(err) < 0.03 * height, err.round(1)  # ~10 px of a ~360 px tall person
    assert (err < 0.1 * height).mean() >= 0.9, err.round(1)  # PCK@0.1
    for name in ("Pelvis", "Spine", "Neck", "Head", "L_Shoulder", "R_Shoulder", "L_Wrist", "R_Wrist"):
        assert err[SKELETON.index(name)] < 0.05 * height, (name, err[SKELETON.index(name)])
    assert estimator.mapping.confidences(conf).min() > 0.5
