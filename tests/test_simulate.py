"""The simulate stage: determinism, no external force, fall handling, artefact layout."""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

import pacerplus.stages.simulate as simulate_pkg
from pacerplus.body import humanoid
from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, standing_root_height
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.simulate.controllers import ReferencePD
from pacerplus.stages.simulate.model import build_sim_model, check_no_external_actuation, hinge_angles
from pacerplus.stages.simulate.runner import simulate
from pacerplus.stages.simulate.search import SearchConfig
from pacerplus.stages.simulate.target import build_target

TINY = {"beam": 2, "samples": 3, "lookahead_steps": 3}


def standing_clip(frames: int, t0: float = 0.0) -> MotionClip:
    lq = a_pose_local_quat()
    z = standing_root_height(lq) + 0.005
    return MotionClip.static(lq, np.array([0.0, 0.0, z]), frames, t0=t0)


def _write_inputs(run_dir: Path, ped: str, clip: MotionClip, mask: np.ndarray) -> None:
    write_npz(run_dir / "seg" / "pose3d" / ped / "reference.npz", meta=clip.to_meta(),
              root_pos=clip.root_pos, local_quat=clip.local_quat, conf=mask.astype(float))
    write_npz(run_dir / "seg" / "masks" / ped / "mask.npz", meta={"fps": 30.0}, mask=mask, t=clip.times)


def _config(**search):
    return load_config(overrides={"simulate": {"search": {**TINY, **search}}})


def test_hinge_angles_match_mujoco_bodies() -> None:
    rng = np.random.default_rng(1)
    clip = standing_clip(1)
    lq = clip.local_quat.copy()
    lq[0, 1:] = humanoid.hinges_to_local_quat(rng.uniform(-0.4, 0.4, 69))
    sim = build_sim_model(None, 1 / 120)
    d = mujoco.MjData(sim.model)
    d.qpos[:3] = clip.root_pos[0]
    d.qpos[3:7] = lq[0, 0]
    d.qpos[7:] = hinge_angles(lq[0])
    mujoco.mj_kinematics(sim.model, d)
    np.testing.assert_allclose(d.xpos[sim.body_ids], MotionClip(clip.root_pos, lq).joint_positions()[0], atol=1e-9)


@pytest.mark.xfail(strict=True, reason="known fault: hinge_angles is the plain XYZ Euler solution again; the limit-aware "
                   "branch made the demo worse (docs/stages/simulate.md): a fix must pass this and keep the demo's figures")
def test_a_knee_bent_past_90_degrees_gives_continuous_targets_inside_its_limits() -> None:
    """The knee bends about its y hinge (0..180 degrees); XYZ Euler angles cap y at 90 degrees, and the
    other solution (x + pi, pi - y, z + pi) is what a knee past 90 degrees is. Targets must not flip."""
    from pacerplus.stages.simulate.target import build_target

    clip = standing_clip(31)
    bend = np.linspace(1.2, 2.0, 31)  # rad, through 90 degrees
    h = np.zeros((31, 69))
    knee = 3 * (SKELETON.index("L_Knee") - 1)
    h[:, knee + 1] = bend
    lq = clip.local_quat.copy()
    lq[:, 1:] = humanoid.hinges_to_local_quat(h)
    target = build_target(MotionClip(clip.root_pos, lq, fps=30.0), np.ones((31, 24), bool))
    np.testing.assert_allclose(target.hinge[:, knee:knee + 3], h[:, knee:knee + 3], atol=1e-6)
    assert np.abs(target.hinge_vel[:, knee:knee + 3]).max() < 1.0  # rad/s: 0.8 rad over 1 s, no 180-degree jump
    np.testing.assert_allclose(hinge_angles(lq[20]), h[20], atol=1e-6)  # one pose alone too


def test_no_actuator_on_root_and_check_catches_one() -> None:
    sim = build_sim_model(None, 1 / 120)
    assert sim.model.nu == 69
    assert all(sim.model.jnt_type[sim.model.actuator_trnid[a, 0]] == mujoco.mjtJoint.mjJNT_HINGE for a in range(69))
    spec = humanoid.build_humanoid_spec()
    act = spec.add_actuator(name="cheat", target="root", trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_motor()
    with pytest.raises(RuntimeError, match="root"):
        check_no_external_actuation(spec.compile())


def test_simulate_code_never_writes_external_forces() -> None:
    """A first, cheap screen (the replay in test_simulate_replay.py is the check that counts)."""
    sources = [inspect.getsource(m) for m in _package_modules()]
    assert sources
    for src in sources:
        assert not re.search(r"[xq]frc_applied\s*(\[[^\]]*\])?\s*[+\-*/]?=", src)
        assert not re.search(r"[xq]frc_applied\[[^\]]*\]\s*\.\s*(fill|put)|mj_applyFT|control_spec|XFRC_APPLIED|QFRC_APPLIED", src)


def _package_modules():
    import importlib
    import pkgutil

    mods = [simulate_pkg]
    for info in pkgutil.walk_packages(simulate_pkg.__path__, simulate_pkg.__name__ + "."):
        mods.append(importlib.import_module(info.name))
    return mods


def test_stage_writes_both_variants_deterministically(tmp_path: Path) -> None:
    clip = standing_clip(16, t0=5.0)
    mask = np.ones((16, 24), bool)
    mask[:, SKELETON.parts["left_arm"]] = False
    _write_inputs(tmp_path, "p1", clip, mask)
    cfg = _config()
    ctx = StageContext("simulate", cfg, tmp_path, tmp_path, "seg", "p1")
    run_stage(ctx)
    out = tmp_path / "seg" / "simulate" / "p1"
    first = {v: (out / v / "sim.npz").read_bytes() for v in ("masked", "full")}
    arrays, meta = read_npz(out / "masked" / "sim.npz")
    assert arrays["qpos"].shape == (16, 76) and arrays["joint_pos"].shape == (16, 24, 3)
    assert arrays["foot_contact"].shape == (16, 4) and arrays["torque"].shape == (16, 69)
    assert arrays["fall"].dtype == bool and not arrays["fall"].any()
    np.testing.assert_array_equal(arrays["mask"], mask)
    np.testing.assert_allclose(arrays["t"], 5.0 + np.arange(16) / 30)
    assert arrays["foot_contact"][-1].any()  # standing on the ground
    assert meta["physics_timestep"] == pytest.approx(cfg["simulate"]["timestep"])
    assert meta["external_force"] == 0.0 and meta["reset_frames"] == [0]  # measured on the live data (test_simulate_replay.py)
    assert meta["integrator"] == cfg["simulate"]["integrator"]
    full, _ = read_npz(out / "full" / "sim.npz")
    assert full["mask"].all()
    run_stage(ctx)
    for v in ("masked", "full"):
        assert (out / v / "sim.npz").read_bytes() == first[v]


def test_thread_count_does_not_change_the_result() -> None:
    clip = standing_clip(10)
    target = build_target(clip, np.ones((10, 24), bool))
    sim = build_sim_model(None, 1 / 120)
    runs = [simulate(sim, target, ReferencePD(), SearchConfig(beam=2, samples=4, lookahead_steps=3, threads=n), None, 3)
            for n in (1, 2)]
    np.testing.assert_array_equal(runs[0].states, runs[1].states)


def test_fall_is_recorded_then_reset_and_run_continues() -> None:
    T = 60
    clip = standing_clip(T)
    clip.root_pos[:2, 1] = [0.0, 0.35]  # the first frames fling the body sideways at ~10 m/s
    clip.root_pos[2:, 1] = 0.35
    target = build_target(clip, np.ones((T, 24), bool))
    sim = build_sim_model(None, 1 / 120)
    cfg = SearchConfig(beam=1, samples=1, lookahead_steps=0, max_retries=0)
    res = simulate(sim, target, ReferencePD(), cfg, None, seed=0, reset_delay=0.3)
    assert len(res.falls) >= 1 and res.fall.any()
    k = res.falls[0]["frame"] + 9  # reset 0.3 s after the fall
    qpos = res.states[:, 1:77]
    assert res.fall[res.falls[0]["frame"]:k + 1].all()
    np.testing.assert_allclose(qpos[k, 7:], target.hinge[k], atol=1e-6)  # reset to the reference pose
    assert abs(qpos[k, 1] - 0.35) < 1e-6
    assert qpos[-1, 2] > 0.7  # standing again at the end
    assert res.states.shape[0] == T


def test_missing_mask_is_a_named_input_error(tmp_path: Path) -> None:
    clip = standing_clip(5)
    write_npz(tmp_path / "seg" / "pose3d" / "p" / "reference.npz", meta={**clip.to_meta(), "t0": 0.0},
              root_pos=clip.root_pos, local_quat=clip.local_quat)
    ctx = StageContext("simulate", _config(), tmp_path, tmp_path, "seg", "p")
    with pytest.raises(InputError, match=r"mask\.npz: file not found"):
        run_stage(ctx)


def test_bilinear_height_matches_heightgrid() -> None:
    from pacerplus.core.heightgrid import HeightGrid
    from pacerplus.stages.simulate.search import bilinear_height

    rng = np.random.default_rng(0)
    grid = HeightGrid(origin=(-1.0, -2.0), cell=0.1, heights=rng.uniform(0, 0.2, (30, 40)))
    xy = rng.uniform([-1.5, -2.5], [3.5, 1.5], (200, 2))  # inside and outside (clamped)
    np.testing.assert_allclose(bilinear_height(grid, xy), grid.height_at(xy), atol=1e-12)
