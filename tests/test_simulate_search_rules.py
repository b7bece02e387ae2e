"""Search rules: how far the beam search backtracks, targets that move on within a 30 Hz frame, and the foot-slide cost."""

from __future__ import annotations

from dataclasses import replace

import mujoco
import numpy as np
import pytest

from pacerplus.motion.clip import MotionClip
from pacerplus.motion.procedural import PedestrianSpec, Stop, generate
from pacerplus.body.skeleton import a_pose_local_quat, standing_root_height
from pacerplus.stages.simulate.controllers import ReferencePD
from pacerplus.stages.simulate.model import FOOT_POINTS, build_sim_model
from pacerplus.stages.simulate.runner import reference_state, simulate
from pacerplus.stages.simulate.search import BeamSearch, CostWeights, SearchConfig
from pacerplus.stages.simulate.target import build_target, planted_feet, steady_pace


def _segments_scored(cfg: SearchConfig) -> int:
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), 31)
    target = build_target(clip, np.ones((31, 24), bool))
    sim = build_sim_model(None, 1 / 120, gain_scale=2.0)
    search = BeamSearch(sim, target, ReferencePD(), cfg, None, np.random.default_rng(0))
    try:
        search.run(reference_state(sim, target, 0, None), 0, 30)
        return search.stats.segments
    finally:
        search.close()


def test_cost_backtracks_go_back_their_own_depth_and_falls_keep_theirs() -> None:
    base = dict(beam=1, samples=2, lookahead_steps=2, backtrack_segments=5, max_retries=1, max_backtracks_per_s=100.0)
    always = dict(base, backtrack_cost=0.0)  # every segment's cost is "too high"
    deep = _segments_scored(SearchConfig(**always))
    shallow = _segments_scored(SearchConfig(**always, cost_backtrack_segments=1))
    assert 10 < shallow < deep  # 10 segments without any backtrack
    never = dict(base, backtrack_cost=1e9)  # standing still: no fall, no cost backtrack
    assert _segments_scored(SearchConfig(**never)) == _segments_scored(SearchConfig(**never, cost_backtrack_segments=1)) == 10


def _walk_search(ramp: bool):
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, duration=1.0), None)
    target = build_target(clip, np.ones((clip.num_frames, 24), bool), None)
    sim = build_sim_model(None, 1 / 120, gain_scale=2.0, leg_armature=0.3)
    cfg = SearchConfig(beam=2, samples=3, lookahead_steps=3, velocity_feedforward=True, target_ramp=ramp)
    return sim, target, cfg, BeamSearch(sim, target, ReferencePD(), cfg, None, np.random.default_rng(0))


def test_target_ramp_moves_the_targets_on_to_the_next_frame_within_a_frame() -> None:
    sim, target, cfg, search = _walk_search(ramp=True)
    try:
        k = 10
        x = reference_state(sim, target, k, None)[None]
        u = search.targets(x, k, np.zeros(len(search.hinges)))
        got, _ = search.step(x, u, k)
        step = search.reference_step(k)
        lead = search.lead
        np.testing.assert_allclose(step, (target.hinge[k + 1] - target.hinge[k]) + lead * (target.hinge_vel[k + 1] - target.hinge_vel[k]), atol=1e-12)
        assert np.abs(step).max() > 0.01  # the walk moves: the check below is not trivial
        m, d = sim.model, mujoco.MjData(sim.model)
        mujoco.mj_setState(m, d, x[0], mujoco.mjtState.mjSTATE_FULLPHYSICS)
        lo, hi = m.actuator_ctrlrange.T
        for j in range(search.substeps):  # by hand: each physics step at its midpoint share of the frame
            d.ctrl[:] = np.clip(u[0] + (j + 0.5) / search.substeps * step, lo, hi)
            mujoco.mj_step(m, d)
        want = np.empty(mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_FULLPHYSICS))
        mujoco.mj_getState(m, d, want, mujoco.mjtState.mjSTATE_FULLPHYSICS)
        np.testing.assert_allclose(got[0], want, atol=1e-9)
        held, _ = search.step(x, u)  # no frame given: the targets hold
        assert np.abs(held[0] - got[0]).max() > 1e-6
    finally:
        search.close()


def test_target_ramp_search_is_deterministic_and_differs_from_held_targets() -> None:
    runs = []
    for ramp in (True, True, False):
        sim, target, cfg, search = _walk_search(ramp)
        search.close()
        runs.append(simulate(sim, target, ReferencePD(), cfg, None, seed=3).states)
    np.testing.assert_array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_foot_slide_cost_is_evaluates_fs_per_step() -> None:
    """The `foot_slide` cost: the sole centre's horizontal step of each foot body whose lowest corner
    is within 2 cm of the ground at both steps (evaluate's FS), nothing for a lifted foot."""
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), 31)
    target = build_target(clip, np.ones((31, 24), bool))
    sim = build_sim_model(None, 1 / 60, gain_scale=2.0, integrator="discrete")
    search = BeamSearch(sim, target, ReferencePD(), SearchConfig(), None, np.random.default_rng(0))
    try:
        data = mujoco.MjData(sim.model)
        mujoco.mj_setState(sim.model, data, reference_state(sim, target, 0, None), mujoco.mjtState.mjSTATE_FULLPHYSICS)
        mujoco.mj_forward(sim.model, data)
        before = np.repeat(data.sensordata[None], 3, axis=0)
        now = before.copy()
        feet = now[:, sim.sensor_foot_points].reshape(3, 4, FOOT_POINTS, 3)
        feet[1, 0, :, 0] += 0.01  # row 1: the left heel body slides 1 cm forward
        feet[2, 0, :, 0] += 0.01  # row 2: the same, lifted 5 cm
        feet[2, 0, :, 2] += 0.05
        now[:, sim.sensor_foot_points] = feet.reshape(3, -1)
        np.testing.assert_allclose(search.foot_slide(before, now), [0.0, 0.01, 0.0], atol=1e-12)
    finally:
        search.close()


def test_steady_pace_is_one_on_a_steady_walk_or_run_and_zero_around_a_stop_and_restart() -> None:
    walk = generate(PedestrianSpec(path=[(0, 0), (40, 0)], speed=1.3, duration=4.0), None)
    run = generate(PedestrianSpec(path=[(0, 0), (40, 0)], speed=2.5, duration=4.0), None)
    stop = generate(PedestrianSpec(path=[(0, 0), (40, 0)], speed=1.3, duration=8.0, stops=[Stop(2.5, 2.0)]), None)
    assert steady_pace(walk.root_pos, 30.0).min() == 1.0
    assert steady_pace(run.root_pos, 30.0).min() == 1.0  # the run's pelvis speed swings within a stride: still steady
    pace = steady_pace(stop.root_pos, 30.0)
    t = stop.times
    assert pace[t < 1.5].min() == 1.0 and pace[t > 7.5].min() == 1.0
    assert pace[(t > 2.5) & (t < 5.5)].max() == 0.0  # slowing down, standing, walking off (and 0.5 s either side)
    x = np.minimum(np.arange(200), 100) * (1.3 / 30)  # 1.3 m/s, halting at frame 100
    halt = steady_pace(np.stack([x, np.zeros(200), np.zeros(200)], axis=1), 30.0)
    # the speed's 1 s average is below 0.8 x 1.3 m/s from frame 92 on; the window of frame k is [k - 15, k + 30]
    assert halt[:62].min() == 1.0 and halt[62] < 1.0 and halt[75] == 0.0
    assert halt[130:].max() == 0.0  # standing


def test_foot_slide_cost_counts_only_where_the_reference_keeps_its_pace() -> None:
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), 31)
    target = build_target(clip, np.ones((31, 24), bool))
    sim = build_sim_model(None, 1 / 60, gain_scale=2.0, integrator="discrete")
    data = mujoco.MjData(sim.model)
    mujoco.mj_setState(sim.model, data, reference_state(sim, target, 0, None), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(sim.model, data)
    before = data.sensordata[None].copy()
    now = before.copy()
    feet = now[:, sim.sensor_foot_points].reshape(1, 4, FOOT_POINTS, 3)
    feet[0, 0, :, 0] += 0.01  # the left heel body slides 1 cm
    now[:, sim.sensor_foot_points] = feet.reshape(1, -1)
    state = reference_state(sim, target, 0, None)[None]
    cfg = SearchConfig(weights=CostWeights(foot_slide=30.0))
    costs = {}
    for pace in (0.0, 0.5, 1.0):
        search = BeamSearch(sim, replace(target, steady=np.full(31, pace)), ReferencePD(), cfg, None, np.random.default_rng(0))
        try:
            obs = search.observe(state)
            costs[pace] = float(search.step_cost(obs, now, 1, before)[0] - search.step_cost(obs, now, 1, None)[0])
        finally:
            search.close()
    assert costs == pytest.approx({0.0: 0.0, 0.5: 0.15, 1.0: 0.3})


def test_planted_feet_is_one_for_a_walk_and_zero_for_a_reference_whose_feet_skate() -> None:
    walk = generate(PedestrianSpec(path=[(0, 0), (40, 0)], speed=1.3, duration=3.0), None)
    assert planted_feet(*walk.fk(), None, 30.0).min() == 1.0
    lq = a_pose_local_quat()
    z = standing_root_height(lq)
    root = np.stack([np.arange(90) * (0.45 / 30), np.zeros(90), np.full(90, z)], axis=1)  # standing, dragged at 0.45 m/s
    skate = MotionClip(fps=30.0, root_pos=root, local_quat=np.repeat(lq[None], 90, axis=0))
    assert planted_feet(*skate.fk(), None, 30.0).max() == 0.0  # 15 mm/frame
    lifted = MotionClip(fps=30.0, root_pos=root + [0.0, 0.0, 0.5], local_quat=skate.local_quat)
    assert planted_feet(*lifted.fk(), None, 30.0).min() == 1.0  # no foot down: nothing to hold
    target = build_target(skate, np.ones((90, 24), bool))
    np.testing.assert_array_equal(target.steady, 0.0)  # the slide cost's weight
