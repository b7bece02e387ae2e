"""MotionClip: save/load, resample, slice, concat with blending, alignment."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import from_scipy, yaw_of, yaw_quat


def turning_clip(T=31, fps=30.0, yaw_rate=0.6, speed=1.2, seed=0) -> MotionClip:
    rng = np.random.default_rng(seed)
    t = np.arange(T) / fps
    yaw = yaw_rate * t
    root = np.stack([speed * t, np.zeros(T), 0.9 + 0.01 * np.sin(6 * t)], 1)
    lq = np.zeros((T, 24, 4))
    lq[..., 0] = 1
    lq[:, 0] = yaw_quat(yaw)
    base = rng.normal(scale=0.2, size=(24, 3))
    rv = base[None] * np.sin(2 * t)[:, None, None]
    lq[:, 1:] = from_scipy(Rotation.from_rotvec(rv[:, 1:].reshape(-1, 3)), (T, 23))
    return MotionClip(root, lq, fps=fps, t0=1.5)


def test_save_load_roundtrip_and_bytes_deterministic(tmp_path):
    clip = turning_clip()
    a = clip.save(tmp_path / "a.npz", provenance={"seed": 3})
    b = clip.save(tmp_path / "b.npz", provenance={"seed": 3})
    assert a.read_bytes() == b.read_bytes()
    back = MotionClip.load(a)
    assert back.fps == 30 and back.t0 == 1.5 and back.meta["seed"] == 3
    assert np.array_equal(back.root_pos, clip.root_pos)
    assert np.array_equal(back.local_quat, clip.local_quat)


def test_load_rejects_bad_file(tmp_path):
    from pacerplus.core.artefacts import write_npz

    write_npz(tmp_path / "bad.npz", meta={"fps": 30}, root_pos=np.zeros((3, 3)))
    with pytest.raises(InputError, match="local_quat"):
        MotionClip.load(tmp_path / "bad.npz")


def test_resample_keeps_motion():
    clip = turning_clip(T=61)
    up = clip.resample(120.0)
    assert up.num_frames == 241 and up.fps == 120
    # every 4th frame coincides with the original
    assert np.allclose(up.root_pos[::4], clip.root_pos)
    assert np.allclose(np.abs(np.sum(up.local_quat[::4] * clip.local_quat, -1)), 1, atol=1e-9)
    # in-between heading is interpolated
    assert np.isclose(up.heading()[2], 0.6 * 2 / 120)
    down = up.resample(30.0)
    assert np.allclose(down.joint_positions(), clip.joint_positions(), atol=1e-9)


def test_slice():
    clip = turning_clip(T=30)
    s = clip.slice(10, 20)
    assert s.num_frames == 10 and np.isclose(s.t0, 1.5 + 10 / 30)
    assert np.array_equal(s.root_pos, clip.root_pos[10:20])
    st = clip.slice_time(1.5 + 5 / 30, 1.5 + 9 / 30)
    assert st.num_frames == 5


def test_align_to_target():
    clip = turning_clip()
    target_q = yaw_quat(2.0)
    out = clip.align_to(np.array([5.0, -3.0, 0.0]), target_q, frame=4)
    assert np.allclose(out.root_pos[4, :2], [5.0, -3.0])
    assert np.isclose(out.root_pos[4, 2], clip.root_pos[4, 2])
    assert np.isclose(out.heading()[4], 2.0)
    # rigid: inter-frame distances kept
    d0 = np.linalg.norm(np.diff(clip.root_pos, axis=0), axis=1)
    d1 = np.linalg.norm(np.diff(out.root_pos, axis=0), axis=1)
    assert np.allclose(d0, d1)


def test_concat_with_blend_is_continuous():
    a = turning_clip(T=30, seed=1)
    b = turning_clip(T=40, seed=2)
    c = a.concat(b, blend_frames=6)
    assert c.num_frames == 30 + 40 - 6
    step = np.linalg.norm(np.diff(c.joint_positions(), axis=0), axis=-1).max()
    hard = a.concat(b, blend_frames=0)
    jump = np.linalg.norm(np.diff(hard.joint_positions(), axis=0), axis=-1).max()
    assert step < 0.4 * jump  # the cross-fade spreads the seam's jump over the window
    # b's frames after the window are b aligned onto a's frame 24
    assert np.allclose(c.root_pos[30:, 2], b.root_pos[6:, 2])
    plain = a.concat(b, blend_frames=0)
    assert plain.num_frames == 30 + 40 - 1
    assert np.allclose(plain.root_pos[29], a.root_pos[29])
