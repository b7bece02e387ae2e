"""Skeleton data, rotations helpers and forward kinematics (numpy vs torch vs hand-checked cases)."""

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from pacerplus.core.rotations import from_scipy, quat_apply, slerp, slerp_series, to_scipy, up_axis, yaw_of, yaw_quat
from pacerplus.body.skeleton import (
    SKELETON,
    a_pose_local_quat,
    fk_numpy,
    fk_torch,
    joint_angular_velocity,
    joint_linear_velocity,
    standing_root_height,
)


def random_quats(rng, shape):
    return from_scipy(Rotation.random(int(np.prod(shape)), random_state=rng), shape)


def test_skeleton_order_parts_and_gains():
    assert SKELETON.num_joints == 24
    assert SKELETON.names[0] == "Pelvis" and SKELETON.parents[0] == -1
    assert all(SKELETON.parents[j] < j for j in range(1, 24))
    assert sorted(SKELETON.smpl_index.tolist()) == list(range(24))
    parts = SKELETON.parts
    assert [SKELETON.names[j] for j in parts["left_arm"]] == ["L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Hand"]
    assert set(parts["lower"]) | set(parts["upper"]) == set(range(24))
    assert not set(parts["lower"]) & set(parts["upper"])
    assert SKELETON.gains[SKELETON.index("L_Hip")].tolist() == [800, 80]
    assert SKELETON.gains[0].tolist() == [0, 0]


def test_rotation_helpers_roundtrip_and_order():
    q = np.array([[np.cos(0.5), 0.0, 0.0, np.sin(0.5)]])  # 1 rad about z, wxyz
    r = to_scipy(q)
    assert np.allclose(r.as_rotvec(), [[0, 0, 1.0]])
    assert np.allclose(from_scipy(r), q)
    assert np.allclose(yaw_of(yaw_quat(np.array([0.3, -2.0]))), [0.3, -2.0])
    mid = slerp(np.array([1.0, 0, 0, 0]), yaw_quat(1.0), 0.25)
    assert np.isclose(yaw_of(mid), 0.25)
    series = slerp_series(np.array([0.0, 1.0]), yaw_quat(np.array([0.0, 1.0])), np.array([0.5]))
    assert np.isclose(yaw_of(series)[0], 0.5)


def test_fk_rest_pose_matches_offsets_sum():
    T = 2
    lq = np.zeros((T, 24, 4))
    lq[..., 0] = 1
    root = np.array([[1.0, 2.0, 3.0], [0.0, 0.0, 1.0]])
    pos, quat = fk_numpy(root, lq)
    rest = SKELETON.rest_positions()
    assert np.allclose(pos - root[:, None], rest[None])
    assert np.allclose(quat[..., 0], 1)


def test_fk_known_rotation():
    lq = np.zeros((1, 24, 4))
    lq[..., 0] = 1
    lq[0, 0] = yaw_quat(np.pi / 2)  # pelvis turned to face +y
    pos, _ = fk_numpy(np.zeros((1, 3)), lq)
    off = SKELETON.offsets[SKELETON.index("L_Hip")]
    assert np.allclose(pos[0, SKELETON.index("L_Hip")], [-off[1], off[0], off[2]])


def test_fk_torch_matches_numpy_and_is_differentiable():
    rng = np.random.default_rng(0)
    lq = random_quats(rng, (5, 24))
    root = rng.normal(size=(5, 3))
    pos_np, quat_np = fk_numpy(root, lq)
    lq_t = torch.tensor(lq, requires_grad=True)
    pos_t, quat_t = fk_torch(torch.tensor(root), lq_t)
    assert np.allclose(pos_t.detach().numpy(), pos_np, atol=1e-9)
    # same rotations up to sign
    dots = np.abs(np.sum(quat_t.detach().numpy() * quat_np, axis=-1))
    assert np.allclose(dots, 1, atol=1e-9)
    pos_t[:, SKELETON.index("L_Hand")].sum().backward()
    assert lq_t.grad is not None and torch.isfinite(lq_t.grad).all() and lq_t.grad.abs().sum() > 0


def test_velocities_of_constant_motion():
    fps = 30.0
    T = 10
    lq = np.zeros((T, 24, 4))
    lq[..., 0] = 1
    lq[:, 0] = yaw_quat(np.arange(T) * 0.02)  # 0.6 rad/s yaw
    root = np.stack([np.arange(T) * 0.05, np.zeros(T), np.ones(T)], 1)  # 1.5 m/s in x
    pos, quat = fk_numpy(root, lq)
    v = joint_linear_velocity(pos, fps)
    w = joint_angular_velocity(quat, fps)
    assert np.allclose(v[:, 0], [1.5, 0, 0])
    assert np.allclose(w[:, :, 2], 0.6) and np.allclose(w[:, :, :2], 0)


def test_a_pose_has_arms_down_and_feet_on_ground():
    pos, _ = fk_numpy(np.zeros((1, 3)), a_pose_local_quat()[None])
    for side in ("L", "R"):
        hand = pos[0, SKELETON.index(f"{side}_Hand")]
        shoulder = pos[0, SKELETON.index(f"{side}_Shoulder")]
        assert hand[2] < shoulder[2] - 0.4  # hanging down
    h = standing_root_height(a_pose_local_quat())
    assert 0.85 < h < 0.95


def test_up_axis_is_the_rotated_z_axis() -> None:
    q = from_scipy(Rotation.random(50, random_state=3))
    np.testing.assert_allclose(up_axis(q), quat_apply(q, np.array([0.0, 0.0, 1.0])), atol=1e-12)
    np.testing.assert_allclose(up_axis(q.reshape(5, 10, 4)), up_axis(q).reshape(5, 10, 3), atol=0)
