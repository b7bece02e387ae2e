"""`simulate.controller: policy` (issue 24): the ONNX network alone drives the humanoid, one rollout, no search.

The model here is a small random MLP exported as the product's ONNX format (what it does is not
the point: the mode's plumbing is). Checked: two runs are equal, the result is physically honest
(the replay check of tests/test_simulate_replay.py reproduces it through plain mj_step, falls and
resets included, and no external force was read), a missing model is one line before any job,
and the mode runs without torch.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.policy.export import onnx_bytes
from pacerplus.policy.net import PolicyMLP
from pacerplus.stages.simulate.policy.observations import OBS_DIM, layout_signature

from test_simulate_replay import TOLERANCE_M, replay  # the physics-honesty check the search's results pass

FRAMES = 30


def _model(path: Path, scale: float = 0.02) -> Path:
    torch.manual_seed(0)
    net = PolicyMLP(OBS_DIM, 69, [16])
    net.set_scales(np.zeros(OBS_DIM), np.ones(OBS_DIM), np.zeros(69), np.full(69, scale))
    meta = {"obs_dim": OBS_DIM, "act_dim": 69, "hidden": [16], "activation": "relu", "layout": layout_signature(),
            "fingerprint": "test", "epochs": 0, "teacher_section": {}}
    path.write_bytes(onnx_bytes(net.eval(), meta))
    return path


def _inputs(run_dir: Path) -> None:
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (20.0, 0.0)], speed=1.3, duration=FRAMES / 30.0), None)
    mask = np.ones((clip.num_frames, 24), bool)
    mask[:, 17:24:2] = False
    write_npz(run_dir / "seg" / "pose3d" / "p" / "reference.npz", meta=clip.to_meta(),
              root_pos=clip.root_pos, local_quat=clip.local_quat, conf=mask.astype(float))
    write_npz(run_dir / "seg" / "masks" / "p" / "mask.npz", meta={"fps": 30.0}, mask=mask, t=clip.times)


def _run(run_dir: Path, model: Path, **over) -> tuple[dict, dict[str, dict], dict]:
    _inputs(run_dir)
    cfg = load_config(overrides={"simulate": {"controller": "policy", "controller_params": {"policy": {"model": str(model)}}, **over}})
    run_stage(StageContext("simulate", cfg, run_dir, run_dir, "seg", "p"))
    out = {v: read_npz(run_dir / "seg" / "simulate" / "p" / v / "sim.npz") for v in cfg["simulate"]["variants"]}
    return cfg, {v: a for v, (a, _) in out.items()}, {v: m for v, (_, m) in out.items()}


def test_policy_mode_is_deterministic_and_replays_through_plain_mj_step(tmp_path: Path) -> None:
    model = _model(tmp_path / "p.onnx")
    cfg, a, meta = _run(tmp_path / "a", model)
    _, b, _ = _run(tmp_path / "b", model)
    for v in a:
        assert meta[v]["controller"] == "policy" and meta[v]["backtracks"] == 0 and meta[v]["external_force"] == 0.0
        assert meta[v]["policy"]["model"] == str(model)
        for key in ("qpos", "ctrl", "fall", "reset_state"):
            assert np.array_equal(a[v][key], b[v][key]), (v, key)
        err = np.abs(replay(a[v], meta[v], cfg["simulate"]) - a[v]["qpos"]).max()
        assert err < TOLERANCE_M, (v, err)
    assert not np.array_equal(a["masked"]["ctrl"], a["full"]["ctrl"])  # the network sees the mask


def test_policy_falls_are_reset_like_the_search_and_replay(tmp_path: Path) -> None:
    model = _model(tmp_path / "p.onnx")
    # a fall height above the standing pelvis: the policy "falls" at once, is reset 0.3 s later, again and again
    cfg, a, meta = _run(tmp_path / "r", model, fall_height=0.95, reset_delay=0.3, variants=["full"])
    m = meta["full"]
    delay = round(0.3 * 30)
    assert m["n_falls"] >= 2 and m["reset_frames"][1:] == [f["frame"] + delay for f in m["falls"] if f["frame"] + delay < FRAMES - 1]
    assert a["full"]["fall"].any()
    assert np.abs(replay(a["full"], m, cfg["simulate"]) - a["full"]["qpos"]).max() < TOLERANCE_M


def test_a_missing_policy_model_is_one_line_before_any_job(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    _inputs(tmp_path / "run")
    user = tmp_path / "user.yaml"
    user.write_text(yaml.safe_dump({"simulate": {"controller": "policy", "controller_params": {"policy": {"model": str(tmp_path / "none.onnx")}}}}))
    code = main(["stage", "simulate", "--log", str(tmp_path), "--run", str(tmp_path / "run"), "--segment", "seg",
                 "--pedestrian", "p", "--config", str(user)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3 and len(err) == 1 and "none.onnx" in err[0] and "policy model not found" in err[0]
    assert not (tmp_path / "run" / "seg" / "simulate" / "p" / "full").exists()


def test_policy_mode_runs_without_torch(tmp_path: Path) -> None:
    model = _model(tmp_path / "p.onnx")
    code = f"""
import sys, numpy as np
from pacerplus.core.config import load_config
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.core.settings import from_section
from pacerplus.stages.simulate.settings import SimulateSettings
from pacerplus.stages.simulate.stage import run_variant
sec = load_config(overrides={{"simulate": {{"controller": "policy", "controller_params": {{"policy": {{"model": {str(model)!r}}}}}}}}})["simulate"]
sec = from_section(SimulateSettings, sec, "simulate")
clip = generate(PedestrianSpec(path=[(0, 0), (9, 0)], speed=1.3, duration=0.3), None)
res, arrays, _ = run_variant(clip, np.ones((clip.num_frames, 24), bool), "full", sec, None, 0, 1, 0)
print(arrays["qpos"].shape[0] == clip.num_frames, "torch" in sys.modules)
"""
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["True", "False"]


def test_the_rollouts_goals_and_fall_test_are_the_searchs(tmp_path: Path) -> None:
    """simulate_policy builds all goals at once and tests falls on contact arrays: the same as target.goal and fall_reason."""
    import mujoco

    from pacerplus.core.heightgrid import HeightGrid
    from pacerplus.core.settings import from_section
    from pacerplus.stages.simulate.settings import SimulateSettings
    from pacerplus.stages.simulate.stage import setting
    from pacerplus.stages.simulate.runner import _fallen, target_goals
    from pacerplus.stages.simulate.search import fall_reason
    from pacerplus.stages.simulate.target import build_target

    xs = np.arange(-2.0, 12.0, 0.05)
    terrain = HeightGrid(origin=(-2.0, -3.0), cell=0.05, heights=np.where(xs > 1.0, 0.1, 0.0)[None].repeat(120, 0))
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (3.0, 0.0), (3.0, 5.0)], speed=1.3, duration=3.0), terrain)
    target = build_target(clip, np.ones((clip.num_frames, 24), bool), terrain)
    for k, g in enumerate(target_goals(target, terrain)):
        ref = target.goal(k, terrain)
        for field in ("root_future", "root_pos", "joint_pos", "hinge_ref", "mask", "height_map", "foot_contact", "com"):
            assert np.array_equal(getattr(g, field), getattr(ref, field)), (k, field)
    sim = setting(from_section(SimulateSettings, load_config()["simulate"], "simulate"), terrain, 1).sim
    d = mujoco.MjData(sim.model)
    is_ground, is_foot = np.zeros(sim.model.ngeom + 1, bool), np.zeros(sim.model.ngeom + 1, bool)
    is_ground[sim.ground_geom_ids], is_foot[sim.foot_geom_ids] = True, True
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(60):  # random poses near and in the ground: pelvis low, body contacts, feet only
        d.qpos[:] = 0
        d.qpos[3] = 1
        d.qpos[:3] = rng.uniform([-1, -1, 0.3], [3, 1, 1.1])
        d.qpos[3:7] = rng.standard_normal(4)
        d.qpos[3:7] /= np.linalg.norm(d.qpos[3:7])
        d.qpos[7:] = rng.uniform(-0.5, 0.5, 69)
        mujoco.mj_forward(sim.model, d)
        gz = float(terrain.height_at(d.qpos[None, :2])[0])
        want = fall_reason(sim, d, gz, 0.5)
        seen.add(want)
        assert _fallen(sim.model, d, gz, 0.5, is_ground, is_foot) == (want is not None)
    assert {"pelvis_low", "body_contact", None} <= seen
