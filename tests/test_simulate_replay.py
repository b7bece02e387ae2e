"""Physics honesty by replay: a simulate result is what plain MuJoCo makes of its own PD targets.

The stage's sim.npz holds the full physics state of every frame it set rather than simulated
(`reset_frames` / `reset_state`: the start and each reset after a fall) and the PD targets applied
from each frame (`ctrl`). Starting from those states, `mujoco.mj_step` with xfrc_applied and
qfrc_applied zero, under each frame's targets, must give back the recorded qpos of every other
frame. A hidden push, a nudge of the state between steps or a residual force would not replay.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import load_config
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.body.skeleton import a_pose_local_quat, standing_root_height
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.settings import SimulateSettings
from pacerplus.stages.simulate.stage import fallback_settings, setting
from pacerplus.stages.simulate.search import BeamSearch

FRAMES = 24
TINY = {"beam": 2, "samples": 3, "lookahead_steps": 3}
# Measured: the replay reproduces every qpos entry (m / rad) to 3e-15 on the walk and 5e-8 on the
# fling (the search's rollout and mj_step run the same arithmetic; only the solver's warm start,
# which the state does not carry, differs). A 1 mm root nudge per step or a 50 N push is off by > 1e-4.
TOLERANCE_M = 1e-6


def _walk_inputs(run_dir: Path) -> None:
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (20.0, 0.0)], speed=1.3, duration=FRAMES / 30.0), None)
    T = clip.num_frames
    mask = np.ones((T, 24), bool)
    mask[:, 17:24:2] = False  # some arm joints infilled
    write_npz(run_dir / "seg" / "pose3d" / "p" / "reference.npz", meta=clip.to_meta(),
              root_pos=clip.root_pos, local_quat=clip.local_quat, conf=mask.astype(float))
    write_npz(run_dir / "seg" / "masks" / "p" / "mask.npz", meta={"fps": 30.0}, mask=mask, t=clip.times)


def _fling_inputs(run_dir: Path) -> None:
    """A standing reference whose root jumps 35 cm sideways at frame 2."""
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), 45)
    clip.root_pos[2:, 1] = 0.35
    mask = np.ones((45, 24), bool)
    write_npz(run_dir / "seg" / "pose3d" / "p" / "reference.npz", meta={**clip.to_meta(), "t0": 0.0},
              root_pos=clip.root_pos, local_quat=clip.local_quat, conf=mask.astype(float))
    write_npz(run_dir / "seg" / "masks" / "p" / "mask.npz", meta={"fps": 30.0}, mask=mask, t=clip.times)


def _simulate(run_dir: Path, fling: bool = False) -> dict:
    if fling:
        _fling_inputs(run_dir)
        search = {"beam": 1, "samples": 1, "lookahead_steps": 0, "max_retries": 0}
        # a fall height above the standing pelvis: every search falls at once, is reset 0.3 s later
        cfg = load_config(overrides={"simulate": {"search": search, "reset_delay": 0.3, "fall_height": 0.95,
                                                  "fallback": [{"leg_armature": 0.01, "search": {"samples": 2}}]}})
    else:
        _walk_inputs(run_dir)
        cfg = load_config(overrides={"simulate": {"search": TINY}})
    run_stage(StageContext("simulate", cfg, run_dir, run_dir, "seg", "p"))
    return cfg


def replay(arrays: dict[str, np.ndarray], meta: dict, section: dict) -> np.ndarray:
    """[T, nq] qpos of a plain mj_step replay of a sim.npz (settings rebuilt from the config section)."""
    assert not section.get("target_ramp"), "with target_ramp the targets move within a frame: ctrl alone does not replay"
    s = from_section(SimulateSettings, section, "simulate")
    settings = [setting(s, None, 1), *(setting(fb, None, 1) for fb in fallback_settings(s))]
    datas = [mujoco.MjData(s.sim.model) for s in settings]
    T = len(arrays["t"])
    owner = np.zeros(T, int)  # which setting simulated from each frame: its window's, else the one before
    for w in sorted(meta["windows"], key=lambda w: w["start"]):
        owner[w["start"]:] = w["setting"]
    resets = dict(zip(meta["reset_frames"], arrays["reset_state"]))
    k0 = meta["start_frame"]
    out = np.empty((T, settings[0].sim.model.nq))
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(settings[0].sim.nstate)
    for k in range(k0, T):
        if k in resets:
            state = resets[k]
        model, d = settings[owner[k]].sim.model, datas[owner[k]]
        mujoco.mj_setState(model, d, state, kind)
        out[k] = d.qpos
        if k == T - 1:
            break
        substeps = max(1, int(round(1.0 / (30.0 * model.opt.timestep))))
        for _ in range(substeps):
            assert not d.xfrc_applied.any() and not d.qfrc_applied.any()
            d.ctrl[:] = arrays["ctrl"][k]
            mujoco.mj_step(model, d)
        mujoco.mj_getState(model, d, state, kind)
    out[:k0] = out[k0]  # frames before the start hold the start state
    return out


def test_reset_frames_and_states_are_in_the_artefact(tmp_path: Path) -> None:
    cfg = _simulate(tmp_path)
    arrays, meta = read_npz(tmp_path / "seg" / "simulate" / "p" / "masked" / "sim.npz")
    assert meta["reset_frames"][0] == meta["start_frame"]
    delay = round(cfg["simulate"]["reset_delay"] * 30)
    assert meta["reset_frames"][1:] == [f["frame"] + delay for f in meta["falls"] if f["frame"] + delay < FRAMES - 1]
    assert arrays["reset_state"].shape == (len(meta["reset_frames"]), setting(from_section(SimulateSettings, cfg["simulate"], "simulate"), None, 1).sim.nstate)
    assert meta["external_force"] == 0.0 and isinstance(meta["external_force"], float)


@pytest.mark.parametrize("variant", ["masked", "full"])
def test_simulated_walk_replays_through_plain_mj_step(tmp_path: Path, variant: str) -> None:
    cfg = _simulate(tmp_path)
    arrays, meta = read_npz(tmp_path / "seg" / "simulate" / "p" / variant / "sim.npz")
    got = replay(arrays, meta, cfg["simulate"])
    err = np.abs(got - arrays["qpos"]).max(axis=1)
    assert err.max() <= TOLERANCE_M, f"frames off the replay: {np.flatnonzero(err > TOLERANCE_M).tolist()} (max {err.max():.3g})"
    assert np.linalg.norm(arrays["qpos"][-1, :2] - arrays["qpos"][meta["start_frame"], :2]) > 0.3  # it walked


def test_falls_resets_and_fallback_windows_replay_too(tmp_path: Path) -> None:
    cfg = _simulate(tmp_path, fling=True)
    arrays, meta = read_npz(tmp_path / "seg" / "simulate" / "p" / "full" / "sim.npz")
    assert meta["n_falls"] >= 1 and len(meta["reset_frames"]) >= 2  # the replay restarts at each listed reset
    err = np.abs(replay(arrays, meta, cfg["simulate"]) - arrays["qpos"]).max(axis=1)
    assert err.max() <= TOLERANCE_M, f"frames off the replay: {np.flatnonzero(err > TOLERANCE_M).tolist()}"
    # without the listed resets the replay cannot follow: the artefact must list them
    unlisted = replay({**arrays, "reset_state": arrays["reset_state"][:1]}, {**meta, "reset_frames": meta["reset_frames"][:1]}, cfg["simulate"])
    assert np.abs(unlisted - arrays["qpos"]).max() > 0.01


def test_a_hidden_root_shift_after_each_step_fails_the_replay(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The check itself can fail: 1 mm of root x added after every searched step."""
    step = BeamSearch.step

    def shifted(self, states, ctrl, k=None):
        x, sens = step(self, states, ctrl, k)
        x[:, 1] += 0.001  # state layout: time, then qpos (root x first)
        return x, sens

    monkeypatch.setattr(BeamSearch, "step", shifted)
    cfg = _simulate(tmp_path)
    monkeypatch.undo()
    arrays, meta = read_npz(tmp_path / "seg" / "simulate" / "p" / "full" / "sim.npz")
    err = np.abs(replay(arrays, meta, cfg["simulate"]) - arrays["qpos"]).max()
    assert err > 100 * TOLERANCE_M


class _PushingPool:
    """The search's rollout pool, with a force on the pelvis through the rollout's control spec."""

    def __init__(self, pool, kind: mujoco.mjtState, index: int, value: float):
        self.pool, self.kind, self.index, self.value = pool, kind, index, value

    def rollout(self, model, datas, states, control, nstep):
        spec = mujoco.mjtState.mjSTATE_CTRL | self.kind
        full = np.zeros(control.shape[:2] + (mujoco.mj_stateSize(model, spec),))
        full[..., :model.nu] = control
        full[..., model.nu + self.index] = self.value
        return self.pool.rollout(model, datas, states, full, control_spec=spec, nstep=nstep)

    def close(self) -> None:
        self.pool.close()


def _push(monkeypatch: pytest.MonkeyPatch, kind: mujoco.mjtState, value: float) -> None:
    init = BeamSearch.__init__

    def pushing_init(self, sim, *args, **kwargs):
        init(self, sim, *args, **kwargs)
        pelvis = int(sim.body_ids[0])
        index = 6 * pelvis if kind == mujoco.mjtState.mjSTATE_XFRC_APPLIED else 0  # pelvis x force / root x dof
        self._pool = _PushingPool(self._pool, kind, index, value)

    monkeypatch.setattr(BeamSearch, "__init__", pushing_init)


@pytest.mark.parametrize("kind", [mujoco.mjtState.mjSTATE_XFRC_APPLIED, mujoco.mjtState.mjSTATE_QFRC_APPLIED])
def test_a_push_through_the_rollout_is_measured_on_the_live_data_and_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                            kind: mujoco.mjtState) -> None:
    """A 500 N push on the pelvis: a state restored from the recorded ones would read 0 (FULLPHYSICS
    carries no applied force); the data that stepped still holds it, and the stage refuses."""
    _push(monkeypatch, kind, 500.0)
    with pytest.raises(RuntimeError, match="external force of 500"):
        _simulate(tmp_path)


def test_a_push_the_guard_missed_would_not_replay(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The replay is a second, independent check: with the live-data guard switched off, a 50 N push is
    still found, as frames that plain mj_step does not reproduce."""
    import pacerplus.stages.simulate.stage as stage

    _push(monkeypatch, mujoco.mjtState.mjSTATE_XFRC_APPLIED, 50.0)
    monkeypatch.setattr(stage, "check_no_applied_force", lambda value: None)
    monkeypatch.setattr(stage, "validate", lambda *args: None)  # the schema too holds external_force at 0
    cfg = _simulate(tmp_path)
    monkeypatch.undo()
    arrays, meta = read_npz(tmp_path / "seg" / "simulate" / "p" / "full" / "sim.npz")
    assert meta["external_force"] == 50.0  # measured, not written
    err = np.abs(replay(arrays, meta, cfg["simulate"]) - arrays["qpos"]).max()
    assert err > 100 * TOLERANCE_M
