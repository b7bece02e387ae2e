"""The examples/ specs run at small size (1.5 s clips, their content windows scaled to fit, a 96x64 video,
controller pd with the tiny search): every output, and the content joints in the simulation."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest
import yaml

from pacerplus.animate.runner import SUMMARY, VIDEO
from pacerplus.core.artefacts import read_npz
from pacerplus.core.catalogue import SIM, read_sim_motion
from pacerplus.core.config import validate
from pacerplus.body.skeleton import SKELETON
from pacerplus.motion.bvh import load_bvh
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.gltf import read_glb
from pacerplus.pipeline.cli import main

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
TINY = "simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n"  # as tests/test_track.py
SECONDS = 1.5
SCENE_SECONDS = 8.0  # the demo preset's clip length (a `from:` pedestrian's base)


def small(spec: dict) -> dict:
    """The spec with every pedestrian cut to SECONDS and its content's times scaled by the same factor."""
    spec = json.loads(json.dumps(spec))
    spec["camera"] = {**spec.get("camera", {}), "width": 96, "height": 64}
    for p in spec["pedestrians"]:
        f = SECONDS / float(p.get("duration", SCENE_SECONDS))
        p["duration"] = SECONDS
        for c in p.get("content", []):
            for k in ("start", "duration", "blend"):
                if k in c:
                    c[k] = round(float(c[k]) * f, 4)
    return spec


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("animate")
    (tmp / "tiny.yaml").write_text(TINY)
    out = {}
    for name in ("wave_at_car", "phone_walk", "cross_behind_car"):
        spec = tmp / f"{name}.yaml"
        spec.write_text(yaml.safe_dump(small(yaml.safe_load((EXAMPLES / f"{name}.yaml").read_text()))))
        assert main(["animate", str(spec), "--out", str(tmp / name), "--controller", "pd", "--config", str(tmp / "tiny.yaml")]) == 0
        out[name] = tmp / name
    return out


def _full_window(summary: dict, k: int = 0) -> np.ndarray:
    """Frames of the first content item with full weight (between the blend ramps)."""
    c = summary["pedestrians"][k]["content"][0]
    t = np.arange(summary["pedestrians"][k]["frames"]) / 30.0
    return np.flatnonzero((t >= c["start"] + c["blend"]) & (t <= c["end"] - c["blend"]))


def test_outputs_and_their_readers(runs: dict[str, Path]) -> None:
    out = runs["wave_at_car"]
    summary = json.loads((out / SUMMARY).read_text())
    m = summary["pedestrians"][0]
    assert m["id"] == "waver" and m["frames"] == 46 and summary["scene"] == {"kind": "preset", "name": "synth_demo_demo_seed0"}
    folder = out / "waver"
    arrays, meta = read_npz(folder / "sim.npz")
    validate(meta, SIM.schema, "sim.npz")
    assert meta["controller"] == "pd" and arrays["qpos"].shape == (46, 76)
    assert MotionClip.load(folder / "reference.npz").num_frames == 46
    sim = read_sim_motion(folder / "sim.npz")
    np.testing.assert_allclose(load_bvh(folder / "waver.animated.bvh").root_pos, sim.root_pos, atol=1e-3)
    assert len(read_glb(folder / "waver.animated.glb").times) == 46
    with np.load(folder / "waver.animated.npz") as z:
        assert len(z["timestamps"]) == 46
    video = imageio.get_reader(out / VIDEO)
    assert video.get_data(0).shape == (64, 96, 3) and video.count_frames() == 46
    video.close()


def test_wave_raises_the_right_wrist_above_the_shoulder_in_the_window(runs: dict[str, Path]) -> None:
    summary = json.loads((runs["wave_at_car"] / SUMMARY).read_text())
    arrays, _ = read_npz(runs["wave_at_car"] / "waver" / "sim.npz")
    jp = arrays["joint_pos"]
    above = jp[:, SKELETON.index("R_Wrist"), 2] > jp[:, SKELETON.index("R_Shoulder"), 2]
    full = _full_window(summary)
    assert len(full) >= 10 and above[full].mean() >= 0.8
    assert not above[:5].any()  # walking before the window: the arm hangs
    arm = SKELETON.indices(["R_Shoulder", "R_Elbow", "R_Wrist"])
    assert arrays["mask"][np.ix_(full, arm)].all()
    assert summary["pedestrians"][0]["falls"] == 0


def test_phone_call_brings_the_right_hand_to_the_head_of_the_scene_pedestrian(runs: dict[str, Path]) -> None:
    summary = json.loads((runs["phone_walk"] / SUMMARY).read_text())
    m = summary["pedestrians"][0]
    assert m["id"] == "ped_legs_phone" and m["from"] == "ped_legs"
    arrays, _ = read_npz(runs["phone_walk"] / "ped_legs_phone" / "sim.npz")
    jp = arrays["joint_pos"]
    d = np.linalg.norm(jp[:, SKELETON.index("R_Wrist")] - jp[:, SKELETON.index("Head")], axis=1)
    full = _full_window(summary)
    assert np.median(d[full]) < 0.3 and d[:3].min() > 0.45
    assert m["trajectory_error_m"] < 0.3


def test_virtual_pedestrian_crosses_behind_the_car_down_the_curb(runs: dict[str, Path]) -> None:
    summary = json.loads((runs["cross_behind_car"] / SUMMARY).read_text())
    m = summary["pedestrians"][0]
    arrays, _ = read_npz(runs["cross_behind_car"] / "crosser" / "sim.npz")
    qpos = arrays["qpos"]
    assert qpos[-1, 1] - qpos[0, 1] > 1.0  # walked across (+y)
    assert abs(qpos[0, 2] - qpos[-1, 2]) < 0.35  # on the ground throughout (the sidewalk is 0.15 m up)
    head = SKELETON.indices(["Neck", "Head"])
    assert arrays["mask"][np.ix_(_full_window(summary), head)].all()
    assert m["content"][0]["tracking_error_mm"] is not None and m["content"][0]["tracking_error_mm"] < 150


def test_summary_schema_rejects_what_readers_would_trip_on(runs: dict[str, Path]) -> None:
    """animate.json is validated when written (so every run above passed); the schema is strict enough to
    catch a summary that lost a pedestrian field or carries a wrong camera kind."""
    from pacerplus.animate.runner import SUMMARY_SCHEMA
    from pacerplus.core.errors import ConfigError

    summary = json.loads((runs["wave_at_car"] / SUMMARY).read_text())
    validate(summary, SUMMARY_SCHEMA, "animate.json")
    broken = json.loads(json.dumps(summary))
    del broken["pedestrians"][0]["trajectory_error_m"]
    wrong_camera = {**summary, "camera": {"kind": "drone"}}
    for bad in (broken, wrong_camera):
        with pytest.raises(ConfigError, match="trajectory_error_m|drone"):
            validate(bad, SUMMARY_SCHEMA, "animate.json")
