"""`simulate.controller: guarded` (issue 24, item 6): the policy drives, the search runs only on flagged windows.

The policy is test_simulate_policy's small random MLP (what it does is not the point: the mode's
plumbing is). Checked: two runs are equal; the result replays through plain mj_step and no external
force was read (a push through the search's rollout is refused); a check threshold of 0 searches
every window, none (no cost, no fall test) gives `controller: policy` bit for bit, falls and
resets included; with a threshold in between exactly the windows whose check cost is above it are
searched, and everything before the first search is the policy's own rollout.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.core.config import load_config
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.simulate import stage as stage_module

from test_simulate_policy import _inputs, _model
import test_simulate_policy
import test_simulate_replay
from test_simulate_replay import TOLERANCE_M, _push, replay

TINY = {"beam": 2, "samples": 3, "lookahead_steps": 3}
NEVER = {"max_cost": None, "check_falls": False}


def _run(run_dir: Path, model: Path, controller: str = "guarded", guarded: dict | None = None, **over) -> tuple[dict, dict, dict]:
    _inputs(run_dir)
    sim = {"controller": controller, "search": TINY, "variants": ["full"],
           "controller_params": {"policy": {"model": str(model)}, "guarded": {"lookahead_steps": 3, "span": 2, **(guarded or {})}}, **over}
    cfg = load_config(overrides={"simulate": sim})
    run_stage(StageContext("simulate", cfg, run_dir, run_dir, "seg", "p"))
    arrays, meta = read_npz(run_dir / "seg" / "simulate" / "p" / "full" / "sim.npz")
    return cfg, arrays, meta


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _model(tmp_path_factory.mktemp("guarded") / "p.onnx")


def test_every_window_searched_at_threshold_0_deterministic_and_replays(tmp_path: Path, model: Path) -> None:
    cfg, a, meta = _run(tmp_path / "a", model, guarded={"max_cost": 0.0})
    _, b, _ = _run(tmp_path / "b", model, guarded={"max_cost": 0.0})
    for key in ("qpos", "ctrl", "fall", "reset_state"):
        assert np.array_equal(a[key], b[key]), key
    g = meta["guarded_windows"]
    assert meta["controller"] == "guarded" and meta["external_force"] == 0.0 and meta["policy"]["model"] == str(model)
    assert g["searched_windows"] == g["windows"] > 0 and g["searches"] == g["checked"] == len(g["search_frames"])
    assert g["search_frames"] == g["check_frames"] and all(c > 0 for c in g["check_cost"])
    assert np.abs(replay(a, meta, cfg["simulate"]) - a["qpos"]).max() < TOLERANCE_M


@pytest.mark.parametrize("over", [{}, {"fall_height": 0.95, "reset_delay": 0.3}], ids=["walk", "falls"])
def test_no_window_searched_is_the_policy_alone_bit_for_bit(tmp_path: Path, model: Path, over: dict) -> None:
    _, pol, pmeta = _run(tmp_path / "p", model, controller="policy", **over)
    # nothing checked at all, then a check that scores (the lookahead on a copy of the data) but never flags
    for i, guarded in enumerate([NEVER, {"max_cost": 1e9, "check_falls": False}]):
        _, a, meta = _run(tmp_path / f"g{i}", model, guarded=guarded, **over)
        g = meta["guarded_windows"]
        assert g["searched_windows"] == g["searches"] == 0 and g["windows"] > 0
        assert (g["check_cost"][0] is None) == (guarded["max_cost"] is None)
        for key in ("qpos", "ctrl", "fall", "reset_state", "torque"):
            assert np.array_equal(a[key], pol[key]), (guarded, key)
        assert meta["falls"] == pmeta["falls"] and meta["reset_frames"] == pmeta["reset_frames"]
    if over:
        assert pmeta["n_falls"] >= 2  # the fall handling was exercised


def test_only_the_windows_the_check_flags_are_searched(tmp_path: Path, model: Path) -> None:
    _, pol, _ = _run(tmp_path / "p", model, controller="policy")
    _, free, fmeta = _run(tmp_path / "f", model, guarded={"max_cost": 1e9, "check_falls": False})
    costs = np.array(fmeta["guarded_windows"]["check_cost"])
    threshold = float(np.median(costs))
    cfg, a, meta = _run(tmp_path / "g", model, guarded={"max_cost": threshold, "check_falls": False})
    g = meta["guarded_windows"]
    assert 0 < g["searches"] < g["checked"]
    flagged = [f for f, c in zip(g["check_frames"], g["check_cost"]) if c > threshold]
    assert g["search_frames"] == flagged
    first = flagged[0]  # the policy's rollout (and its check) up to the first flagged window
    assert first == fmeta["guarded_windows"]["check_frames"][int(np.argmax(costs > threshold))]
    assert np.array_equal(a["ctrl"][:first], pol["ctrl"][:first]) and np.array_equal(a["qpos"][:first + 1], pol["qpos"][:first + 1])
    assert not np.array_equal(a["ctrl"][first:first + 3], pol["ctrl"][first:first + 3])
    assert np.abs(replay(a, meta, cfg["simulate"]) - a["qpos"]).max() < TOLERANCE_M
    assert meta["external_force"] == 0.0 and a["qpos"].shape[0] == len(a["t"])


def test_a_push_in_the_guarded_search_is_refused(tmp_path: Path, model: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _push(monkeypatch, mujoco.mjtState.mjSTATE_XFRC_APPLIED, 500.0)
    with pytest.raises(RuntimeError, match="external force of 500"):
        _run(tmp_path, model, guarded={"max_cost": 0.0})


def test_where_the_small_search_still_falls_the_full_search_redoes_the_stretch(tmp_path: Path, model: Path) -> None:
    """Escalation: a one-sample small search (the policy's own targets) falls where the policy does; with
    `escalate: speed` the full search (backtracking included) redoes those stretches, deterministically."""
    small = {"max_cost": None, "beam": 1, "samples": 1, "sigma": 0.0, "escalate_windows": 4}
    over = {"fall_height": 0.95, "reset_delay": 0.3}
    _, off, off_meta = _run(tmp_path / "off", model, guarded={**small, "escalate": None}, **over)
    cfg, a, meta = _run(tmp_path / "a", model, guarded=small, **over)
    _, b, _ = _run(tmp_path / "b", model, guarded=small, **over)
    g, g_off = meta["guarded_windows"], off_meta["guarded_windows"]
    assert g_off["escalations"] == 0 and off_meta["n_falls"] >= 1
    assert g["escalations"] >= 1 and set(g["escalate_frames"]) <= set(g["search_frames"]) and g["escalate_cpu_s"] > 0
    first = g["escalate_frames"][0]  # up to the first escalation both runs are the same
    assert np.array_equal(a["ctrl"][:first], off["ctrl"][:first])
    assert not np.array_equal(a["ctrl"][first:first + 3], off["ctrl"][first:first + 3])
    for key in ("qpos", "ctrl", "fall", "reset_state"):
        assert np.array_equal(a[key], b[key]), key
    assert meta["external_force"] == 0.0
    assert np.abs(replay(a, meta, cfg["simulate"]) - a["qpos"]).max() < TOLERANCE_M


def test_where_the_full_search_falls_too_a_fallback_setting_redoes_the_stretch(
        tmp_path: Path, model: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`escalate_fallbacks`: the main setting's fall height (0.95 m) fails every search; a fallback setting
    whose own fall height is 0.3 m (the same physics: the config cannot set that, so it is patched in)
    gets its full search through, so its path is kept, recorded as setting 1, and replays."""
    fallback = lambda s: [replace(s, fallback=(), fall_height=0.3)]  # noqa: E731
    monkeypatch.setattr(stage_module, "fallback_settings", fallback)
    monkeypatch.setattr(test_simulate_replay, "fallback_settings", fallback)  # its replay rebuilds the same settings
    small = {"max_cost": None, "beam": 1, "samples": 1, "sigma": 0.0, "escalate_windows": 4}
    over = {"fall_height": 0.95, "reset_delay": 0.3}
    _, off, off_meta = _run(tmp_path / "off", model, guarded={**small, "escalate_fallbacks": False}, **over)
    cfg, a, meta = _run(tmp_path / "a", model, guarded=small, **over)
    g, g_off = meta["guarded_windows"], off_meta["guarded_windows"]
    assert g_off["fallback_searches"] == 0 and {w["setting"] for w in off_meta["windows"]} == {0}
    assert g["fallback_searches"] >= 1 and meta["fallback_searches"] == g["fallback_searches"]
    first = g["fallback_frames"][0]
    assert first == g_off["escalate_frames"][0]  # the same run up to the first escalation (its full search fell)
    assert np.array_equal(a["ctrl"][:first], off["ctrl"][:first])
    fb = [w for w in meta["windows"] if w["setting"] == 1]
    assert fb and fb[0]["start"] == first and meta["n_falls"] < off_meta["n_falls"]
    pieces = sorted(meta["windows"], key=lambda w: w["start"])  # the pieces tile the simulated frames
    assert pieces[0]["start"] == meta["start_frame"] and pieces[-1]["end"] == len(a["t"]) - 1
    assert all(p["end"] == q["start"] for p, q in zip(pieces, pieces[1:]))
    assert meta["external_force"] == 0.0
    assert np.abs(replay(a, meta, cfg["simulate"]) - a["qpos"]).max() < TOLERANCE_M


def test_an_escalation_with_a_lead_starts_that_far_back_but_never_before_the_last_reset(
        tmp_path: Path, model: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """`escalate_lead`: the full search starts 0.2 s (6 frames) before the flagged window, clamped to the last
    reset; without a lead it starts at the window. A 2 s walk whose policy stumbles after ~1 s."""
    monkeypatch.setattr(test_simulate_policy, "FRAMES", 60)
    small = {"max_cost": None, "beam": 1, "samples": 1, "sigma": 0.0, "escalate_windows": 4}
    over = {"fall_height": 0.8, "reset_delay": 0.3}
    _, base, base_meta = _run(tmp_path / "base", model, guarded=small, **over)
    cfg, a, meta = _run(tmp_path / "a", model, guarded={**small, "escalate_lead": 0.2}, **over)
    g, g_base = meta["guarded_windows"], base_meta["guarded_windows"]
    assert g_base["escalations"] >= 1 and g_base["escalate_frames"] == g_base["search_frames"][:g_base["escalations"]]
    assert g["escalations"] >= 1
    for e, window in zip(g["escalate_frames"], g["search_frames"]):  # here every search escalates, from its window less the lead
        last_reset = max(r for r in meta["reset_frames"] if r <= window)
        assert e == max(last_reset, window - 6)
    first = g["escalate_frames"][0]
    assert first == g_base["escalate_frames"][0] - 6  # the first one leads back in full
    assert np.array_equal(a["ctrl"][:first], base["ctrl"][:first])
    assert not np.array_equal(a["ctrl"][first:first + 6], base["ctrl"][first:first + 6])
    assert np.abs(replay(a, meta, cfg["simulate"]) - a["qpos"]).max() < TOLERANCE_M
