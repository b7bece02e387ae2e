"""Pieces of the physics tracker: PD around the reference rate, leg armature, the controllers, ramped offsets."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pacerplus.core.config import load_config
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.rotations import yaw_of
from pacerplus.body.skeleton import SKELETON, fk_numpy
from pacerplus.body.feet import foot_points
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.controllers import CONTROLLERS, ReferencePD, SpeedPD, build_controller
from pacerplus.stages.simulate.controllers.speed import BalanceGains
from pacerplus.stages.simulate.settings import ContactSettings, SimulateSettings, SpeedParams
from pacerplus.stages.simulate.stage import smooth_trajectory
from pacerplus.stages.simulate.interface import Observation
from pacerplus.stages.simulate.model import (FOOT_POINTS, build_sim_model, integrator_name, leg_dofs, local_quat_from_hinges,
                                             qpos_from_pose)
from pacerplus.stages.simulate.runner import reference_state, simulate
from pacerplus.stages.simulate.search import SearchConfig, velocity_lead
from pacerplus.stages.simulate.target import build_target


def _walk(terrain: HeightGrid | None, duration: float = 3.0):
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=duration), terrain)
    return clip, build_target(clip, np.ones((clip.num_frames, 24), bool), terrain)


def test_velocity_lead_turns_the_position_actuator_into_pd_around_the_reference_rate() -> None:
    sim = build_sim_model(None, 1 / 120, gain_scale=2.0)
    m = sim.model
    lead = velocity_lead(m)
    np.testing.assert_allclose(lead, 0.1)  # the skeleton yaml's kd / kp, unchanged by gain_scale
    d = mujoco.MjData(m)
    rng = np.random.default_rng(0)
    d.qpos[7:] = rng.uniform(-0.2, 0.2, m.nu)
    d.qvel[6:] = rng.uniform(-1.0, 1.0, m.nu)
    q_ref, qd_ref = rng.uniform(-0.2, 0.2, m.nu), rng.uniform(-1.0, 1.0, m.nu)
    d.ctrl[:] = q_ref + lead * qd_ref
    mujoco.mj_forward(m, d)
    kp, kd = m.actuator_gainprm[:, 0], -m.actuator_biasprm[:, 2]
    lo, hi = m.actuator_ctrlrange.T
    inside = (d.ctrl > lo) & (d.ctrl < hi)  # targets outside the joint range are clamped by MuJoCo
    assert inside.sum() > 50
    want = kp * (q_ref - d.qpos[7:]) + kd * (qd_ref - d.qvel[6:])
    np.testing.assert_allclose(d.actuator_force[inside], want[inside], atol=1e-8)


def test_leg_armature_sets_only_the_leg_hinges() -> None:
    m = build_sim_model(None, 1 / 120, armature=0.02, leg_armature=0.3).model
    legs = leg_dofs(m)
    assert len(legs) == 8 * 3
    names = {mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, int(m.dof_jntid[i])).rsplit("_", 1)[0] for i in legs}
    assert names == {"L_Hip", "L_Knee", "L_Ankle", "L_Toe", "R_Hip", "R_Knee", "R_Ankle", "R_Toe"}
    np.testing.assert_allclose(m.dof_armature[legs], 0.3)
    others = np.setdiff1d(np.arange(6, m.nv), legs)
    np.testing.assert_allclose(m.dof_armature[others], 0.02)
    np.testing.assert_allclose(m.dof_armature[:6], 0.0)  # the free root stays unactuated and bare


def test_the_registry_holds_the_controllers_and_their_params() -> None:
    assert set(CONTROLLERS) == {"pd", "speed", "policy", "guarded"}
    assert CONTROLLERS["pd"].params is None and CONTROLLERS["speed"].params is SpeedParams
    assert CONTROLLERS["speed"].searched and not CONTROLLERS["policy"].searched
    assert CONTROLLERS["guarded"].guarded and not CONTROLLERS["guarded"].searched and not CONTROLLERS["policy"].guarded
    assert type(build_controller(SimulateSettings(controller="pd"))) is ReferencePD


def _settings(speed: dict | None = None) -> SimulateSettings:
    """The default simulate settings, `speed` merged over the speed controller's params."""
    section = load_config(None, overrides={"simulate": {"controller_params": {"speed": speed or {}}}})["simulate"]
    return from_section(SimulateSettings, section, "simulate")


def _speed_act(speed: float, feedback: dict | None = None) -> tuple[np.ndarray, object]:
    """The speed controller (the default, `feedback` merged over its settings) at one frame of a clip
    at `speed`, for three states: at the reference velocity but 0.3 m off the path, 0.5 m/s too
    slow, 0.5 m/s too fast."""
    clip = generate(PedestrianSpec(path=[(0, 0), (30, 0)], speed=speed, duration=3.0))
    target = build_target(clip, np.ones((clip.num_frames, 24), bool))
    k = 40
    goal = target.goal(k, None)
    q = qpos_from_pose(clip.root_pos[k] + [0.3, 0.2, 0.0], clip.local_quat[k])
    q[7:] = target.hinge[k]
    v = np.zeros((3, 75))
    v[:, :3] = target.root_vel[k]
    v[1, 0] -= 0.5
    v[2, 0] += 0.5
    ctl = build_controller(_settings(feedback))  # the default: speed
    return ctl.act(Observation(np.repeat(q[None], 3, axis=0), v, np.zeros(3)), goal), goal


def test_velocity_feedback_alone_corrects_a_run_only_for_its_velocity_error() -> None:
    out, goal = _speed_act(2.5, {"position_rate": 0.0, "stance_ankle_position": 0.0})
    assert np.allclose(out[0], goal.hinge_ref)  # position error alone: nothing
    slow, fast = out[1] - goal.hinge_ref, out[2] - goal.hinge_ref
    changed = np.flatnonzero(np.abs(slow) > 1e-9)
    legs = {3 * (SKELETON.index(f"{s}_{j}") - 1) + a for s in "LR" for j in ("Hip", "Ankle") for a in (0, 1)}
    assert len(changed) >= 2 and set(changed.tolist()) <= legs  # hip / ankle pitch and roll only
    assert np.abs(slow).max() > 0.1
    assert np.allclose(slow, -fast)  # linear in the error


def test_speed_controller_makes_up_a_lag_by_foot_placement_and_push_off() -> None:
    """A body d behind its reference (at its velocity) is corrected like one on the path moving
    position_rate x d too slow, plus a harder push-off on the stance ankle."""
    clip = generate(PedestrianSpec(path=[(0, 0), (30, 0)], speed=2.5, duration=3.0))
    target = build_target(clip, np.ones((clip.num_frames, 24), bool))
    ctl = build_controller(_settings())
    fb = load_config(None)["simulate"]["controller_params"]["speed"]
    assert fb["position_rate"] > 0 and fb["stance_ankle_position"] > 0
    lag = 0.02  # small enough that no correction is clipped
    contact = target.foot_contact[20:] > 0.5
    for side in (0, 1):  # a frame on each stance foot alone
        k = 20 + int(np.flatnonzero(contact[:, side] & ~contact[:, 1 - side])[0])
        goal = target.goal(k, None)
        yaw = float(yaw_of(goal.root_quat))
        forward = np.array([np.cos(yaw), np.sin(yaw)])
        q = np.repeat(qpos_from_pose(clip.root_pos[k], clip.local_quat[k])[None], 2, axis=0)
        q[0, :2] -= lag * forward  # behind
        v = np.zeros((2, 75))
        v[:, :3] = target.root_vel[k]
        v[1, :2] -= fb["position_rate"] * lag * forward  # on the path, slower
        behind, slow = ctl.corrections(Observation(q, v, np.zeros(2)), goal)
        ankle_pitch = [3 * (SKELETON.index(f"{s}_Ankle") - 1) + 1 for s in "LR"]
        push = np.zeros(69)
        push[ankle_pitch] = -fb["stance_ankle_position"] * lag * np.clip(goal.foot_contact, 0, 1)
        assert np.abs(push).max() > 0.01 and np.abs(slow).max() > 0.1
        np.testing.assert_allclose(behind, slow + push, atol=1e-9)


def test_speed_feedback_settings_reach_the_controller() -> None:
    fb = {"scale": 0.5, "from_speed": 1.0, "full_speed": 3.0, "outputs": ["stance_hip", "stance_ankle"],
          "position_rate": 2.0, "stance_ankle_position": 0.3}
    s = _settings(fb)
    ctl = build_controller(s)
    assert ctl.speeds == (1.0, 3.0) and ctl.position_rate == 2.0
    tuned = np.asarray(BalanceGains().sagittal)
    assert np.allclose(ctl._sag[:, 3], [0.5 * tuned[0, 3], 0.0, 0.5 * tuned[2, 3]])  # rows: stance hip, swing hip, stance ankle
    position = np.zeros((3, 3))
    position[2, 2] = 0.3  # the stance ankle's push-off from the position error, alone
    assert np.allclose(ctl._sag[:, :3], position) and np.allclose(ctl._lat[:, :3], 0.0)
    assert type(build_controller(s, name="pd")) is ReferencePD
    with pytest.raises(ValueError, match="unknown feedback outputs"):
        SpeedPD(outputs=("knee",))


def test_speed_controller_is_the_plain_pd_at_walking_speed() -> None:
    out, goal = _speed_act(1.3)
    assert np.array_equal(out, np.repeat(goal.hinge_ref[None], 3, axis=0))


def test_ramped_offsets_search_is_deterministic_and_differs_from_stepped() -> None:
    clip, target = _walk(None, duration=1.0)
    sim = build_sim_model(None, 1 / 120, gain_scale=2.0, leg_armature=0.3)
    runs = []
    for ramp in (True, True, False):
        cfg = SearchConfig(beam=2, samples=3, lookahead_steps=3, sigma=0.05, ramp_offsets=ramp, velocity_feedforward=True)
        runs.append(simulate(sim, target, ReferencePD(), cfg, None, seed=3).states)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def _speed(clip: MotionClip) -> np.ndarray:
    return np.linalg.norm(np.diff(clip.root_pos[:, :2], axis=0), axis=1) * clip.fps


def test_trajectory_smoothing_removes_the_box_track_jitter_and_keeps_the_path() -> None:
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=4.0), None)
    rng = np.random.default_rng(0)
    root = clip.root_pos.copy()
    root[:, :2] += rng.normal(0.0, 0.03, (clip.num_frames, 2))  # 3 cm of 30 Hz jitter
    jittery = MotionClip(root, clip.local_quat, fps=clip.fps, t0=clip.t0)
    smooth = smooth_trajectory(jittery, 0.2)
    assert _speed(smooth).std() < 0.25 * _speed(jittery).std()
    inner = slice(15, -15)  # away from the clip ends, the smoothed path stays on the true one
    assert np.abs(smooth.root_pos[inner, :2] - clip.root_pos[inner, :2]).max() < 0.03
    np.testing.assert_array_equal(smooth.root_pos[:, 2], jittery.root_pos[:, 2])  # height untouched
    np.testing.assert_allclose(smooth.local_quat, jittery.local_quat, atol=1e-12)
    assert smooth_trajectory(jittery, 0.0) is jittery
    line = clip.root_pos.copy()
    line[:, 0] = 1.3 * np.arange(clip.num_frames) / clip.fps  # constant velocity: passes unchanged, ends included
    line[:, 1] = 0.0
    straight = MotionClip(line, clip.local_quat, fps=clip.fps, t0=clip.t0)
    np.testing.assert_allclose(smooth_trajectory(straight, 0.2).root_pos, line, atol=1e-9)


def _loaded_foot_slip(integrator: str) -> float:
    """Median slip speed (m/s) of loaded (> 20 N) foot contacts over 0.5 s of plain reference PD from a walking frame."""
    _, target = _walk(None)
    sim = build_sim_model(None, 1 / 120, gain_scale=2.0, leg_armature=0.3, integrator=integrator)
    m, d = sim.model, mujoco.MjData(sim.model)
    mujoco.mj_setState(m, d, reference_state(sim, target, 20, None), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    lead = velocity_lead(m)
    feet = set(sim.foot_geom_ids.tolist())
    jac, force, slips = np.zeros((3, m.nv)), np.zeros(6), []
    for k in range(20, 35):
        g = target.goal(k, None)
        d.ctrl[:] = g.hinge_ref + lead * g.hinge_vel
        for _ in range(4):
            mujoco.mj_step(m, d)
            for i in range(d.ncon):
                c = d.contact[i]
                geom = c.geom1 if c.geom1 in feet else c.geom2 if c.geom2 in feet else None
                mujoco.mj_contactForce(m, d, i, force)
                if geom is None or force[0] < 20.0:
                    continue
                mujoco.mj_jac(m, d, jac, None, c.pos, int(m.geom_bodyid[geom]))
                slips.append(np.linalg.norm((jac @ d.qvel)[:2]))
    assert len(slips) > 50
    return float(np.median(slips))


def test_discrete_integrator_is_selected_and_lets_loaded_feet_slip_less() -> None:
    discrete_model = build_sim_model(None, 1 / 60, integrator="discrete").model
    assert discrete_model.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE
    assert integrator_name(discrete_model) == "discrete"  # what the stage records in sim.json
    assert build_sim_model(None, 1 / 60).model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    with pytest.raises(ValueError, match="unknown integrator"):
        build_sim_model(None, 1 / 60, integrator="rk5")
    fast, discrete = _loaded_foot_slip("implicitfast"), _loaded_foot_slip("discrete")
    assert discrete < 0.5 * fast, (fast, discrete)


def test_foot_friction_sets_only_the_foot_geoms() -> None:
    base = build_sim_model(None, 1 / 60)
    sim = build_sim_model(None, 1 / 60, contact=ContactSettings(foot_friction=1.5))
    feet = sim.foot_geom_ids
    assert len(feet) >= 4
    np.testing.assert_allclose(sim.model.geom_friction[feet, 0], 1.5)
    others = np.setdiff1d(np.arange(sim.model.ngeom), feet)
    np.testing.assert_array_equal(sim.model.geom_friction[others], base.model.geom_friction[others])
    np.testing.assert_array_equal(sim.model.geom_friction[feet, 1:], base.model.geom_friction[feet, 1:])


def test_foot_point_sensors_are_the_evaluate_stages_foot_points() -> None:
    """The search's foot-slide cost reads the same points evaluate's FS uses: sole centre xy, lowest corner z."""
    clip = generate(PedestrianSpec(path=[(0, 0), (10, 0)], speed=1.3, duration=2.0))
    sim = build_sim_model(None, 1 / 60, 2.0, integrator="discrete")
    data = mujoco.MjData(sim.model)
    pos, quat = clip.fk()
    want = foot_points(pos, quat)
    for k in (10, 25, 40):  # different gait phases: heel-off, swing, heel strike
        data.qpos[:] = qpos_from_pose(clip.root_pos[k], clip.local_quat[k])
        mujoco.mj_forward(sim.model, data)
        got = data.sensordata[sim.sensor_foot_points].reshape(4, FOOT_POINTS, 3)
        np.testing.assert_allclose(got[:, 0, :2], want[k, :, :2], atol=1e-9)
        np.testing.assert_allclose(got[:, 1:, 2].min(axis=1), want[k, :, 2], atol=1e-9)
