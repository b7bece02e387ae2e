"""Fallback settings: a window that falls is searched again with another body/search setting."""

from __future__ import annotations

import numpy as np
import pytest

from pacerplus.core.config import load_config
from pacerplus.core.errors import ConfigError
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import a_pose_local_quat, standing_root_height
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.settings import SimulateSettings
from pacerplus.stages.simulate.stage import fallback_settings, run_variant
from pacerplus.stages.simulate.controllers import ReferencePD
from pacerplus.stages.simulate.model import build_sim_model
from pacerplus.stages.simulate.recorder import record
from pacerplus.stages.simulate.runner import Setting, simulate
from pacerplus.stages.simulate.search import SearchConfig
from pacerplus.stages.simulate.target import build_target

CFG = SearchConfig(beam=1, samples=2, lookahead_steps=2, max_retries=0)


def _standing_target(frames: int):
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), frames)
    return build_target(clip, np.ones((frames, 24), bool))


def test_falling_window_is_redone_with_the_fallback_and_the_furthest_kept() -> None:
    target = _standing_target(45)
    weak = build_sim_model(None, 1 / 120, gain_scale=0.02)  # cannot hold the body up
    strong = build_sim_model(None, 1 / 120, gain_scale=2.0)
    alone = simulate(weak, target, ReferencePD(), CFG, None, seed=0, reset_delay=0.2)
    assert alone.falls and alone.attempts == 0 and alone.windows[0]["setting"] == 0
    res = simulate(weak, target, ReferencePD(), CFG, None, seed=0, reset_delay=0.2, fallbacks=[Setting(strong, CFG)])
    assert res.falls == [] and res.attempts == 1
    assert res.windows == [{"start": 0, "end": 44, "setting": 1}]
    assert res.states[-1, 3] > 0.8  # qpos z (state = [time, qpos, ...]): still standing
    again = simulate(weak, target, ReferencePD(), CFG, None, seed=0, reset_delay=0.2, fallbacks=[Setting(strong, CFG)])
    np.testing.assert_array_equal(res.states, again.states)


def test_main_setting_takes_over_again_after_a_short_patch() -> None:
    target = _standing_target(60)
    weak = build_sim_model(None, 1 / 120, gain_scale=0.02)
    strong = build_sim_model(None, 1 / 120, gain_scale=2.0)
    res = simulate(weak, target, ReferencePD(), CFG, None, seed=0, fallbacks=[Setting(strong, CFG)],
                   fallback_lead=0.3, fallback_hold=0.3)
    assert res.falls == []
    used = [w["setting"] for w in res.windows]
    assert 1 in used and any(a == 1 and b == 0 for a, b in zip(used, used[1:]))  # main resumed after a patch
    assert res.windows[0]["start"] == 0 and res.windows[-1]["end"] == 59
    assert all(a["end"] == b["start"] for a, b in zip(res.windows, res.windows[1:]))  # contiguous pieces


def test_window_that_does_not_fall_never_runs_the_fallback() -> None:
    target = _standing_target(20)
    strong = build_sim_model(None, 1 / 120, gain_scale=2.0)
    plain = simulate(strong, target, ReferencePD(), CFG, None, seed=0)
    res = simulate(strong, target, ReferencePD(), CFG, None, seed=0, fallbacks=[Setting(build_sim_model(None, 1 / 120, gain_scale=0.02), CFG)])
    assert res.attempts == 0 and [w["setting"] for w in res.windows] == [0]
    np.testing.assert_array_equal(res.states, plain.states)


def test_fallback_entries_merge_over_the_section_and_bad_keys_are_named() -> None:
    section = load_config(overrides={"simulate": {"leg_armature": 0.3, "fallback": [{"leg_armature": 0.01, "search": {"sigma": 0.2}}]}})["simulate"]
    (fb,) = fallback_settings(from_section(SimulateSettings, section, "simulate"))
    assert fb.leg_armature == 0.01 and fb.search.sigma == 0.2
    assert fb.search.beam == section["search"]["beam"] and fb.fallback == ()
    with pytest.raises(ConfigError, match=r"fallback\[0\].*sigmaa"):
        fallback_settings(from_section(SimulateSettings, {**section, "fallback": [{"search": {"sigmaa": 0.2}}]}, "simulate"))
    with pytest.raises(ConfigError):
        load_config(overrides={"simulate": {"fallback": [{"timestep": 0.01}]}})


def test_stage_records_fallback_frames_with_the_fallback_gains() -> None:
    lq = a_pose_local_quat()
    clip = MotionClip.static(lq, np.array([0.0, 0.0, standing_root_height(lq) + 0.005]), 30)
    tiny = {"beam": 1, "samples": 2, "lookahead_steps": 2, "max_retries": 0}
    section = load_config(overrides={"simulate": {"gain_scale": 0.02, "search": tiny, "fallback": [{"gain_scale": 2.0}]}})["simulate"]
    res, arrays, meta = run_variant(clip, np.ones((30, 24), bool), "full", from_section(SimulateSettings, section, "simulate"),
                                    None, 0, 1, 0)
    assert meta["windows"] == [{"start": 0, "end": 29, "setting": 1}] and meta["n_falls"] == 0
    strong = build_sim_model(None, section["timestep"], gain_scale=2.0)
    weak = build_sim_model(None, section["timestep"], gain_scale=0.02)
    np.testing.assert_allclose(arrays["torque"][:29], record(strong, res.states[:29], res.ctrl[:29]).torque)
    assert not np.allclose(arrays["torque"][:29], record(weak, res.states[:29], res.ctrl[:29]).torque)
