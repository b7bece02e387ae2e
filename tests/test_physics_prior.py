"""The infill prior: slerp between confident frames, procedural gait for hidden legs."""

from __future__ import annotations

import numpy as np

from pacerplus.pipeline.motion.procedural import PedestrianSpec, Style, generate
from pacerplus.pipeline.rotations import from_euler, to_euler
from pacerplus.pipeline.skeleton import SKELETON
from pacerplus.stages.evaluate import metrics
from pacerplus.stages.simulate.prior import LEG_JOINTS, infill, interpolate, interpolate_joint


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
    np.testing.assert_array_equal(prior.root_pos, clip.root_pos)
    keep = mask.copy()
    np.testing.assert_allclose(prior.local_quat[keep], clip.local_quat[keep], atol=1e-12)
    # the hidden knees still bend and straighten (a gait, not a frozen pose)
    knee = to_euler("XYZ", prior.local_quat[45:105, SKELETON.index("L_Knee")])[:, 1]
    assert knee.max() - knee.min() > 0.4
