"""The infill prior: slerp between confident frames, procedural gait for hidden legs."""

from __future__ import annotations

import numpy as np

from pacerplus.motion.procedural import PedestrianSpec, Style, generate
from pacerplus.core.rotations import from_euler, quat_mul, to_euler, to_scipy, yaw_of
from pacerplus.body.skeleton import SKELETON
from pacerplus.stages.evaluate import metrics
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import fk_numpy, foot_lowest_points
from pacerplus.stages.simulate.prior import BLEND, LEG_JOINTS, edge_weights, infill, interpolate, interpolate_joint


def test_interpolate_joint_slerps_gaps_and_holds_ends() -> None:
    angles = np.array([0.0, 0.0, 0.0, 0.0, 0.8, 0.0])
    q = from_euler("x", angles[:, None])
    valid = np.array([False, True, False, False, True, False])
    out = interpolate_joint(q, valid, np.array([1.0, 0, 0, 0]))
    got = to_euler("xyz", out)[:, 0]
    np.testing.assert_allclose(got, [0.0, 0.0, 0.8 / 3, 1.6 / 3, 0.8, 0.8], atol=1e-9)
    never = interpolate_joint(q, np.zeros(6, bool), np.array([0.0, 1.0, 0.0, 0.0]))
    assert np.allclose(np.abs(never[:, 1]), 1.0)


def test_hidden_legs_get_a_phase_aligned_gait_better_than_interpolation() -> None:
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=5.0, style=Style()))
    mask = np.ones((clip.num_frames, 24), bool)
    legs = list(LEG_JOINTS)
    mask[45:105, legs[:4]] = False  # left leg hidden for 2 s
    mask[45:105, legs[4:]] = False
    prior = infill(clip, mask)
    lin = interpolate(clip, mask)
    gt = clip.joint_positions()
    err_prior = metrics.mpjpe(prior.joint_positions(), gt, ~mask)
    err_lin = metrics.mpjpe(lin.joint_positions(), gt, ~mask)
    assert err_prior < 0.5 * err_lin
    np.testing.assert_array_equal(prior.root_pos[:, :2], clip.root_pos[:, :2])
    outside = np.r_[0:45 - BLEND, 105 + BLEND:clip.num_frames]
    np.testing.assert_array_equal(prior.root_pos[outside], clip.root_pos[outside])
    assert np.abs(prior.root_pos[:, 2] - clip.root_pos[:, 2]).max() < 0.03  # the gait's own height: close to the truth
    keep = mask.copy()
    np.testing.assert_allclose(prior.local_quat[keep], clip.local_quat[keep], atol=1e-12)
    # the hidden knees still bend and straighten (a gait, not a frozen pose)
    knee = to_euler("XYZ", prior.local_quat[45:105, SKELETON.index("L_Knee")])[:, 1]
    assert knee.max() - knee.min() > 0.4


def _lowest_foot_z(clip) -> np.ndarray:
    pos, quat = fk_numpy(clip.root_pos, clip.local_quat)
    return foot_lowest_points(pos, quat)[..., 2].min(axis=1)


def test_a_pelvis_perceived_too_low_is_lifted_where_the_legs_are_infilled() -> None:
    step = HeightGrid(origin=(-2.0, -2.0), cell=0.05, heights=np.full((80, 600), 0.15))  # a 15 cm plateau
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=4.0, style=Style()), step)
    low = clip.root_pos.copy()
    low[:, 2] -= 0.5  # the pedestrian's hidden legs were estimated bent: pelvis far too low
    bad = MotionClip(low, clip.local_quat, fps=clip.fps, t0=clip.t0)
    mask = np.ones((clip.num_frames, 24), bool)
    mask[30:90, list(LEG_JOINTS)] = False
    prior = infill(bad, mask, step)
    feet = _lowest_foot_z(prior)
    np.testing.assert_allclose(feet[30:90], 0.15, atol=1e-6)  # on the plateau, not 0.5 m under it
    np.testing.assert_array_equal(prior.root_pos[:30 - BLEND], low[:30 - BLEND])  # trusted legs: the reference's height
    np.testing.assert_array_equal(prior.root_pos[90 + BLEND:], low[90 + BLEND:])
    lift = prior.root_pos[:, 2] - low[:, 2]
    assert 0 < lift[30 - BLEND] < lift[30 - 1] < lift[30]  # blended in, no jump


def test_edge_weights_ramp_over_blend_frames() -> None:
    flags = np.zeros(30, bool)
    flags[10:15] = True
    w = edge_weights(flags)
    assert (w[10:15] == 1).all() and w[9] == 1 - 1 / (BLEND + 1) and w[10 - BLEND - 1] == 0 and w[15 + BLEND] == 0
    assert not edge_weights(np.zeros(5, bool)).any()


def test_an_untrusted_pelvis_stands_upright_on_the_reference_heading() -> None:
    clip = generate(PedestrianSpec(path=[(0, 0), (0, 20)], speed=1.3, duration=3.0, style=Style()))
    lq = clip.local_quat.copy()
    lq[:, 0] = quat_mul(lq[:, 0], from_euler("y", np.full((clip.num_frames, 1), 0.35)))  # pitched 20 degrees: plausible
    tilted = MotionClip(clip.root_pos, lq, fps=clip.fps, t0=clip.t0)
    mask = np.ones((clip.num_frames, 24), bool)
    mask[30:60, 0] = False
    prior = infill(tilted, mask)
    up = to_scipy(prior.local_quat[:, 0]).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up[30:60], [[0.0, 0.0, 1.0]] * 30, atol=1e-9)  # upright where the pelvis is untrusted
    np.testing.assert_allclose(yaw_of(prior.local_quat[30:60, 0]), yaw_of(lq[30:60, 0]), atol=1e-9)  # same heading
    np.testing.assert_array_equal(prior.local_quat[: 30 - BLEND, 0], tilted.local_quat[: 30 - BLEND, 0])  # trusted: untouched
    assert up[30 - BLEND, 2] < up[29, 2] < 1.0  # blended in


def test_a_trusted_pelvis_tilted_past_max_tilt_is_replaced_too() -> None:
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=3.0, style=Style()))
    lq = clip.local_quat.copy()
    lq[40:60, 0] = quat_mul(lq[40:60, 0], from_euler("y", np.full((20, 1), 1.2)))
    tilted = MotionClip(clip.root_pos, lq, fps=clip.fps, t0=clip.t0)
    prior = infill(tilted, np.ones((clip.num_frames, 24), bool))  # every joint trusted
    up = to_scipy(prior.local_quat[:, 0]).apply([0.0, 0.0, 1.0])
    np.testing.assert_allclose(up[40:60, 2], 1.0, atol=1e-9)
    np.testing.assert_array_equal(prior.local_quat[: 40 - BLEND, 0], tilted.local_quat[: 40 - BLEND, 0])  # ~5 degrees: kept
    feet = _lowest_foot_z(prior)
    np.testing.assert_allclose(feet[40:60], 0.0, atol=1e-6)  # the upright pose grounded
