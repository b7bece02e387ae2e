"""Each metric of docs/CONVENTIONS.md against a hand-computed value on a hand-made motion."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.stages.evaluate import metrics as m


def walking_body(T: int = 20, seed: int = 0) -> np.ndarray:
    """[T, 24, 3] a rigid random body translating 4 cm/frame along x, 0.9 m up."""
    rng = np.random.default_rng(seed)
    body = rng.normal(scale=0.3, size=(24, 3))
    body[0] = 0.0
    path = np.stack([0.04 * np.arange(T), np.zeros(T), np.full(T, 0.9)], axis=1)
    return body[None] + path[:, None]


def test_constant_offset_gives_gmpjpe_100mm_and_mpjpe_0():
    gt = walking_body()
    pred = gt + np.array([0.06, 0.08, 0.0])  # |offset| = 10 cm
    assert m.g_mpjpe(pred, gt) * 1000 == pytest.approx(100.0)
    assert m.mpjpe(pred, gt) * 1000 == pytest.approx(0.0, abs=1e-9)
    assert m.velocity_error(pred, gt) == pytest.approx(0.0, abs=1e-12)
    assert m.accel_error(pred, gt) == pytest.approx(0.0, abs=1e-12)


def test_mpjpe_one_joint_off_by_24mm():
    gt = walking_body()
    pred = gt.copy()
    pred[:, 5, 1] += 0.024  # one joint of 24 off by 24 mm -> mean 1 mm
    assert m.mpjpe(pred, gt) * 1000 == pytest.approx(1.0)
    sel = np.zeros((20, 24), bool)
    sel[:, 5] = True
    assert m.mpjpe(pred, gt, select=sel) * 1000 == pytest.approx(24.0)
    sel[:, 5] = False
    sel[:, 6] = True
    assert m.mpjpe(pred, gt, select=sel) == pytest.approx(0.0)


def test_mpjpe_uses_given_roots():
    gt = walking_body()
    pred = gt.copy()
    pred[:, 0] += np.array([0.0, 0.05, 0.0])  # pelvis off: root-relative error of the other 23 joints is 5 cm
    assert m.mpjpe(pred, gt) * 1000 == pytest.approx(50.0 * 23 / 24)
    # against an explicit root (mid of joints 1 and 5) the pelvis error alone counts: 50/24 mm
    root = lambda j: 0.5 * (j[:, 1] + j[:, 5])  # noqa: E731
    assert m.mpjpe(pred, gt, pred_root=root(pred), ref_root=root(gt)) * 1000 == pytest.approx(50.0 / 24)


def test_empty_selection_is_nan_not_zero():
    gt = walking_body()
    assert np.isnan(m.g_mpjpe(gt, gt, select=np.zeros((20, 24), bool)))


def test_pa_mpjpe_removes_similarity_but_not_shape_error():
    gt = walking_body()
    rot = Rotation.from_euler("xyz", [0.3, -0.5, 1.1])
    pred = 1.3 * rot.apply(gt.reshape(-1, 3)).reshape(gt.shape) + np.array([1.0, -2.0, 0.5])
    assert m.pa_mpjpe(pred, gt) == pytest.approx(0.0, abs=1e-9)
    assert m.mpjpe(pred, gt) > 0.05
    # a deformation cannot be aligned away, and the least-squares fit can only lower the RMS
    # error: one joint of 24 moved 24 mm has RMS 24/sqrt(24) mm before alignment
    shaped = gt.copy()
    shaped[:, 7] += np.array([0.0, 0.0, 0.024])
    assert 0.0 < m.pa_mpjpe(shaped, gt) * 1000 < 24.0 / np.sqrt(24.0)


def test_velocity_error_of_a_joint_drifting_3mm_per_frame():
    gt = walking_body()
    pred = gt.copy()
    pred[:, 2, 0] += 0.003 * np.arange(20)  # one joint drifts 3 mm/frame -> 3/24 mm/frame
    assert m.velocity_error(pred, gt) * 1000 == pytest.approx(3.0 / 24)
    assert m.accel_error(pred, gt) == pytest.approx(0.0, abs=1e-12)  # constant drift: no accel


def test_accel_error_and_jitter_of_a_single_spike():
    gt = walking_body(T=5)
    pred = gt.copy()
    pred[2, :, 2] += 0.01  # every joint 1 cm up at frame 2 only
    # second differences at t=1,2,3: +1, -2, +1 cm -> mean 4/3 cm
    assert m.accel_error(pred, gt) * 1000 == pytest.approx(40.0 / 3)
    # the body moves at constant velocity, so its own jitter is the spike's
    assert m.jitter(pred) * 1000 == pytest.approx(40.0 / 3)
    assert m.jitter(gt) == pytest.approx(0.0, abs=1e-12)


def test_selection_of_a_difference_needs_every_frame_it_spans():
    gt = walking_body(T=5)
    pred = gt.copy()
    pred[2, :, 2] += 0.01
    sel = np.ones((5, 24), bool)
    sel[1] = False  # the triples (0,1,2) and (1,2,3) are gone; (2,3,4) is left: |+1 cm|
    assert m.accel_error(pred, gt, select=sel) * 1000 == pytest.approx(10.0)


def feet_on_ground(T: int = 11) -> np.ndarray:
    """[T, 4, 3] four foot points resting 5 mm above z = 0."""
    pts = np.zeros((T, 4, 3))
    pts[:, :, 0] = np.arange(4) * 0.2
    pts[:, :, 2] = 0.005
    return pts


def test_foot_dragged_1cm_per_frame_in_contact_gives_fs_10mm():
    feet = feet_on_ground()
    feet[:, 0, 0] += 0.01 * np.arange(11)  # foot 0 dragged; the other three stand still
    feet[:, 1:, 2] = 0.30  # the other feet are in the air: not contact events
    ground = np.zeros((11, 4))
    assert m.foot_sliding(feet, ground) * 1000 == pytest.approx(10.0)


def test_fs_counts_only_frames_in_contact_at_both_ends():
    feet = feet_on_ground(T=4)
    feet[:, 0, 0] += 0.01 * np.arange(4)
    feet[:, 1:, 2] = 0.3
    feet[3, 0, 2] = 0.05  # lifted at the last frame: only 2 events of 1 cm remain
    feet[1:, 0, 0] += 0.0  # unchanged
    ground = np.zeros((4, 4))
    assert m.foot_sliding(feet, ground) * 1000 == pytest.approx(10.0)
    feet[2, 0, 0] += 0.02  # event 1->2 is 3 cm, event 2->3 is gone (lifted), so mean(1, 3) = 2 cm
    assert m.foot_sliding(feet, ground) * 1000 == pytest.approx(20.0)


def test_fs_split_by_place_in_the_contact_run_and_by_touching_frames_adds_up_to_fs():
    """One stance of foot 0 over frames 1-5 (steps 1-2 .. 4-5 are its contact steps): it slides
    5 mm at touchdown, 1 mm twice in stance and 9 mm at lift-off; foot 1 stands still on frames
    0-6 and never touches in the simulator's contacts (hovering)."""
    T = 7
    feet = feet_on_ground(T=T)
    feet[:, 2:, 2] = 0.3  # feet 2 and 3 in the air
    feet[[0, 6], 0, 2] = 0.05  # foot 0 up before frame 1 and after frame 5
    feet[:, 0, 0] = np.cumsum([0.0, 0.0, 0.005, 0.001, 0.001, 0.009, 0.02])
    ground = np.zeros((T, 4))
    split = m.foot_sliding_split(feet, ground)
    events = 4 + 6  # foot 0: steps 1-2 .. 4-5; foot 1: steps 0-1 .. 5-6
    assert split["touchdown"] * 1000 == pytest.approx(5 / events)
    assert split["stance"] * 1000 == pytest.approx(2 / events)
    assert split["lift_off"] * 1000 == pytest.approx(9 / events)
    assert sum(split.values()) == pytest.approx(m.foot_sliding(feet, ground))
    touching = np.zeros((T, 4), bool)
    touching[1:5, 0] = True  # foot 0 touches on frames 1-4 (not at 5: the lift-off step touches at one end)
    split = m.foot_sliding_split(feet, ground, touching=touching)
    assert split["touching_2"] * 1000 == pytest.approx(7 / events)
    assert split["touching_1"] * 1000 == pytest.approx(9 / events)
    assert split["touching_0"] == 0.0  # foot 1 hovers, but still
    assert split["touching_2"] + split["touching_1"] + split["touching_0"] == pytest.approx(m.foot_sliding(feet, ground))
    with pytest.raises(ValueError, match="touching has shape"):
        m.foot_sliding_split(feet, ground, touching=touching[:, :2])
    assert np.isnan(m.foot_sliding_split(feet + np.array([0, 0, 1.0]), ground)["stance"])  # no contact at all


def test_gait_timing_counts_a_leg_down_when_either_foot_body_is_and_leaves_out_cut_stretches():
    T = 16
    feet = feet_on_ground(T=T)
    feet[..., 2] = 0.3  # all up ...
    feet[2:6, 0, 2] = 0.0  # ... but the left heel on frames 2-5
    feet[6, 1, 2] = 0.01  # and the left toe on frame 6 (within 2 cm): the left stance is frames 2-6
    feet[10:13, 0, 2] = 0.0  # a second left stance, 3 frames
    feet[0:4, 2, 2] = 0.0  # right: down from the clip start (cut: left out) ...
    feet[8:10, 3, 2] = 0.0  # ... a 2-frame stance on the toe ...
    feet[14:, 2, 2] = 0.0  # ... and down at the clip end (cut)
    timing = m.gait_timing(feet, np.zeros((T, 4)))
    assert timing["contact_frames"] == pytest.approx((5 + 3 + 2) / 3)
    assert timing["flight_share"] == pytest.approx(2 / T)  # no leg down on frames 7 and 13 only
    assert np.isnan(m.gait_timing(feet[:1], np.zeros((1, 4)))["contact_frames"])


def test_foot_penetration_and_float():
    feet = feet_on_ground(T=4)
    feet[0, 2, 2] = -0.012  # 12 mm below at frame 0
    feet[1, 3, 2] = -0.004  # 4 mm below at frame 1
    ground = np.zeros((4, 4))
    assert m.foot_penetration(feet, ground) * 1000 == pytest.approx((12 + 4) / 4)
    raised = feet.copy()
    raised[:, :, 2] = 0.03  # 3 cm above everywhere
    ref_contact = np.zeros((4, 4), bool)
    ref_contact[:, 0] = True
    assert m.foot_float(raised, ground, ref_contact) * 1000 == pytest.approx(30.0)
    assert m.foot_penetration(raised, ground) == 0.0
    # terrain 1 cm up lowers every height by 1 cm
    assert m.foot_float(raised, ground + 0.01, ref_contact) * 1000 == pytest.approx(20.0)


def test_trajectory_error_and_falls():
    t = np.arange(10, dtype=float)
    target = np.stack([t, np.zeros(10)], axis=1)
    root = target + np.array([0.3, 0.4])
    assert m.trajectory_error(root, target) == pytest.approx(0.5)
    pelvis_h = np.full(10, 0.9)
    pelvis_h[7:] = 0.2
    declared = np.zeros(10, bool)
    declared[2] = True
    assert m.fall_frames(pelvis_h).sum() == 3
    assert m.fall_frames(pelvis_h, declared).sum() == 4


def test_per_frame_error_matches_the_means():
    gt = walking_body()
    pred = gt + np.array([0.0, 0.0, 0.02])
    curve = m.per_frame_error(pred, gt)
    assert curve.shape == (20,)
    assert np.allclose(curve, 0.02)
    assert np.allclose(m.per_frame_error(pred, gt, relative=True), 0.0)
