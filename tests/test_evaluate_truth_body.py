"""A synthetic pedestrian with a body of its own (limbs unlike the skeleton's) is scored against the
joints the generator wrote, not against FK of its rotations on the skeleton."""

from __future__ import annotations

import numpy as np

from pacerplus.core.artefacts import write_npz
from pacerplus.core.catalogue import read_ground_truth_joints
from pacerplus.motion.clip import MotionClip
from pacerplus.stages.evaluate.inputs import clip_track


def _clip(n: int = 12) -> MotionClip:
    rng = np.random.default_rng(0)
    root = np.stack([np.linspace(0, 1, n), np.zeros(n), np.full(n, 0.9)], axis=1)
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 24, 1)) + 0.05 * rng.standard_normal((n, 24, 4))
    quat /= np.linalg.norm(quat, axis=-1, keepdims=True)
    return MotionClip(root, quat, fps=30.0, t0=0.0)


def test_own_body_truth_uses_the_stored_joints(tmp_path) -> None:
    clip = _clip()
    fk = clip.joint_positions()
    own = fk * np.array([1.0, 1.0, 1.12])  # a taller body: every joint higher than the skeleton's
    path = tmp_path / "ped.npz"
    write_npz(path, meta={**clip.to_meta(), "body_file": "bodies/ped.json"}, root_pos=clip.root_pos,
              local_quat=clip.local_quat, joint_pos=own.astype(np.float32))
    _, joints = read_ground_truth_joints(path)
    np.testing.assert_allclose(joints, own, atol=1e-6)
    shift = np.array([1.0, 2.0, 0.0])
    track = clip_track(*read_ground_truth_joints(path)[:1], shift, joints)
    np.testing.assert_allclose(track.joints, own - shift, atol=1e-6)


def test_skeleton_truth_is_fk_as_before(tmp_path) -> None:
    clip = _clip()
    path = clip.save(tmp_path / "ped.npz")
    loaded, joints = read_ground_truth_joints(path)
    np.testing.assert_array_equal(joints, loaded.joint_positions())  # float64 FK, not the float32 copy
