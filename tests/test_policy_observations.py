"""The policy's observation layout, masking, heading-frame invariance, normaliser round trip, actions."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from pacerplus.core.errors import InputError
from pacerplus.motion.procedural import PedestrianSpec, Style, generate
from pacerplus.core.rotations import quat_mul, yaw_quat
from pacerplus.stages.simulate.policy import actions as A
from pacerplus.stages.simulate.policy import observations as O
from pacerplus.stages.simulate.model import build_sim_model
from pacerplus.stages.simulate.runner import reference_state
from pacerplus.stages.simulate.target import build_target


@pytest.fixture(scope="module")
def scene():
    """A short walk on a slope-and-bumps ground: sim, target, states of 4 reference frames."""
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 5)], speed=1.4, duration=1.5, style=Style()))
    mask = np.ones((clip.num_frames, 24), bool)
    mask[10:, 14:19] = False  # left arm hidden from frame 10
    target = build_target(clip, mask)
    sim = build_sim_model(None, 1 / 60, gain_scale=2.0)
    frames = np.array([3, 12, 20, 30])
    states = np.stack([reference_state(sim, target, int(k), None) for k in frames])
    states[:, 1 + sim.model.nq:] += np.random.default_rng(0).normal(0, 0.3, states[:, 1 + sim.model.nq:].shape)  # some velocity
    return sim, target, frames, states


def ground(xy: np.ndarray) -> np.ndarray:
    xy = np.asarray(xy, float)
    return 0.05 * xy[:, 0] + 0.03 * np.sin(2.0 * xy[:, 1])


def _obs(scene, grd=ground, body=None, ref=None):
    sim, target, frames, states = scene
    lead = np.full(69, 0.05)
    body = body or O.body_state(sim, states)
    ref = ref or O.reference_frames(target, frames, A.nominal_ctrl(target, frames, lead))
    return O.observe(body, ref, grd), body, ref


def test_layout_slices_tile_the_vector_and_sizes_match(scene) -> None:
    sizes = {name: int(np.prod(shape)) for name, shape in O.LAYOUT}
    assert sum(sizes.values()) == O.OBS_DIM
    stops = [0] + [O.SLICES[name].stop for name, _ in O.LAYOUT]
    starts = [O.SLICES[name].start for name, _ in O.LAYOUT]
    assert starts == stops[:-1]  # contiguous, in layout order
    assert sizes["future_root"] == 20 and sizes["height_map"] == 121 and sizes["mask"] == 24
    obs, _, _ = _obs(scene)
    assert obs.shape == (4, O.OBS_DIM) and np.isfinite(obs).all()
    assert O.layout_signature()[0] == ["root_height", 1]


def test_masked_joints_are_zeroed_and_their_reference_is_not_seen(scene) -> None:
    obs, body, ref = _obs(scene)
    m = ref.mask.astype(float)
    assert (m[1:, 14:19] == 0).all() and (m[0] == 1).all()
    np.testing.assert_array_equal(obs[:, O.SLICES["mask"]], m)
    for name in O.MASKED:
        block = obs[:, O.SLICES[name]].reshape(4, 24, -1)
        assert (block[~ref.mask] == 0).all()
        assert (np.abs(block[ref.mask]).sum(axis=-1) > 0).mean() > 0.9
    moved = replace(ref, joint_pos=ref.joint_pos + np.where(ref.mask[..., None], 0.0, 0.4),
                    joint_rot=np.where(ref.mask[..., None], ref.joint_rot, np.array([0.0, 1.0, 0.0, 0.0])))
    obs2, _, _ = _obs(scene, body=body, ref=moved)
    np.testing.assert_array_equal(obs, obs2)  # a hidden joint's reference changes nothing
    tracked = replace(ref, joint_pos=ref.joint_pos + np.where(ref.mask[..., None], 0.1, 0.0))
    assert not np.allclose(_obs(scene, body=body, ref=tracked)[0], obs)


def _rotate_world(body: O.BodyState, ref: O.RefFrames, yaw: float, t: np.ndarray):
    qz = yaw_quat(yaw)
    Rz = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    p = lambda x: x @ Rz.T + t  # noqa: E731
    v = lambda x: x @ Rz.T  # noqa: E731
    q = lambda x: quat_mul(np.broadcast_to(qz, x.shape), x)  # noqa: E731
    body2 = O.BodyState(p(body.root_pos), q(body.root_quat), body.hinge, body.hinge_vel, p(body.body_pos),
                        q(body.body_quat), v(body.body_vel), v(body.body_angvel))
    ref2 = replace(ref, root_pos=p(ref.root_pos), root_quat=q(ref.root_quat), root_vel=v(ref.root_vel),
                   root_future=p(ref.root_future), joint_pos=p(ref.joint_pos), joint_rot=q(ref.joint_rot))

    def ground2(xy: np.ndarray) -> np.ndarray:
        back = (np.asarray(xy, float) - t[:2]) @ Rz[:2, :2]  # inverse rotation
        return ground(back) + t[2]

    return body2, ref2, ground2


@pytest.mark.parametrize("yaw", [0.7, -2.5, np.pi])
def test_rotating_and_translating_the_world_about_z_changes_nothing(scene, yaw: float) -> None:
    obs, body, ref = _obs(scene)
    body2, ref2, ground2 = _rotate_world(body, ref, yaw, np.array([3.0, -7.0, 0.4]))
    obs2, _, _ = _obs(scene, grd=ground2, body=body2, ref=ref2)
    np.testing.assert_allclose(obs2, obs, atol=1e-9)
    assert np.abs(obs[:, O.SLICES["height_map"]]).max() > 0.01  # the sloped ground is seen


def test_body_velocities_match_mujoco(scene) -> None:
    sim, _, _, states = scene
    body = O.body_state(sim, states)
    d = mujoco.MjData(sim.model)
    res = np.zeros(6)
    mujoco.mj_setState(sim.model, d, states[2], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(sim.model, d)
    for j, bid in enumerate(sim.body_ids):
        mujoco.mj_objectVelocity(sim.model, d, mujoco.mjtObj.mjOBJ_XBODY, bid, res, 0)
        np.testing.assert_allclose(body.body_angvel[2, j], res[:3], atol=1e-9)
        np.testing.assert_allclose(body.body_vel[2, j], res[3:], atol=1e-9)
        np.testing.assert_allclose(body.body_pos[2, j], d.xpos[bid], atol=1e-12)


def test_normalizer_round_trip_and_running_statistics(tmp_path) -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(3.0, 2.0, (500, O.OBS_DIM))
    x[:, 0] = 1.0  # a constant feature
    n = O.ObsNormalizer()
    for chunk in np.array_split(x, 7):
        n.update(chunk)
    np.testing.assert_allclose(n.mean, x.mean(axis=0), atol=1e-10)
    np.testing.assert_allclose(n.var, x.var(axis=0), atol=1e-9)
    assert n.count == 500 and n.std[0] == n.min_std
    n.save(tmp_path / "norm.npz")
    m = O.ObsNormalizer.load(tmp_path / "norm.npz")
    np.testing.assert_array_equal(m.normalize(x[:5]), n.normalize(x[:5]))
    assert m.count == n.count and np.abs(m.normalize(x)).max() <= m.clip
    bad = n.state_dict()
    bad["layout"] = [["other", O.OBS_DIM]]
    with pytest.raises(InputError):
        O.ObsNormalizer.from_state_dict(bad)


def test_action_round_trip_and_clipping(scene) -> None:
    sim, target, frames, _ = scene
    lead = A.action_lead(sim, {"velocity_feedforward": True})
    assert (lead > 0).all()
    assert (A.action_lead(sim, {"velocity_feedforward": False}) == 0).all()
    nom = A.nominal_ctrl(target, frames, lead)
    np.testing.assert_allclose(nom, target.hinge[frames] + lead * target.hinge_vel[frames])
    act = np.random.default_rng(2).normal(0, 0.05, nom.shape)
    ctrl = A.ctrl_from_action(act, nom, sim)
    lo, hi = sim.model.actuator_ctrlrange[:, 0], sim.model.actuator_ctrlrange[:, 1]
    inside = ~sim.model.actuator_ctrllimited.astype(bool) | ((nom + act >= lo) & (nom + act <= hi))
    assert inside.mean() > 0.9
    np.testing.assert_allclose(A.action_from_ctrl(ctrl, nom)[inside], act[inside], atol=1e-12)
    assert ((np.isclose(ctrl, lo) | np.isclose(ctrl, hi))[~inside]).all()  # the rest sits on a range bound
    limited = sim.model.actuator_ctrllimited.astype(bool)
    if limited.any():
        big = A.ctrl_from_action(np.full_like(act, 100.0), nom, sim)
        np.testing.assert_array_equal(big[:, limited], np.broadcast_to(sim.model.actuator_ctrlrange[limited, 1], big[:, limited].shape))


def test_policy_controller_sees_what_observe_sees_and_zero_action_follows_the_reference(scene) -> None:
    from pacerplus.stages.simulate.policy.controller import PolicyController
    from pacerplus.stages.simulate.interface import Observation

    sim, target, frames, states = scene
    lead = A.action_lead(sim, {"velocity_feedforward": True})
    seen = []
    ctl = PolicyController(sim, None, lead, O.ObsNormalizer(), lambda x: seen.append(x) or np.zeros((x.shape[0], 69)))
    nq, nv = sim.model.nq, sim.model.nv
    k = int(frames[1])
    batch = Observation(qpos=states[:, 1:1 + nq], qvel=states[:, 1 + nq:1 + nq + nv], ground_z=np.zeros(4))
    ctrl = ctl.act(batch, target.goal(k, None))
    nominal = A.nominal_ctrl(target, np.full(4, k), lead)
    np.testing.assert_allclose(ctrl, A.ctrl_from_action(np.zeros((4, 69)), nominal, sim))
    direct = O.observe(O.body_state(sim, states), O.reference_frames(target, np.full(4, k), nominal), O.terrain_ground(None))
    np.testing.assert_allclose(seen[0], np.clip(direct, -5, 5).astype(np.float32), rtol=1e-6, atol=1e-6)  # identity normaliser, clip 5
