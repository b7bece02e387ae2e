"""The demo preset keeps its designed story (slow: ~1-2 min)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_json, read_npz
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
from pacerplus.synth.generate import generate_preset
from pacerplus.synth.presets import preset_scenarios
from pacerplus.synth.terrain import terrain_height

SEGMENT = "synth_demo_demo_seed0"


@pytest.mark.slow
def test_demo_story(tmp_path: Path) -> None:
    generate_preset("demo", 0, tmp_path, width=640, height=427)
    truth = tmp_path / "ground_truth" / SEGMENT
    scene = read_json(truth / "scene.json")
    assert scene["pedestrian_ids"] == ["ped_legs", "ped_wave", "ped_curb"] and scene["duration"] == 8.0
    lower = SKELETON.part_mask("lower")
    legs, _ = read_npz(truth / "visibility" / "ped_legs.npz")
    front = legs["visible"][:, 0]  # FRONT
    assert (~front[45:, lower]).all()  # the parked car hides its legs once it waits
    assert front[45:, SKELETON.index("Head")].all()
    wave = MotionClip.load(truth / "pedestrians" / "ped_wave.npz").joint_positions()
    hand, head = wave[:, SKELETON.index("R_Hand"), 2], wave[:, SKELETON.index("Head"), 2]
    assert (hand > head).mean() > 0.4  # waves above its head
    curb = MotionClip.load(truth / "pedestrians" / "ped_curb.npz").joint_positions()
    (sc,) = preset_scenarios("demo", 0)
    ankle = curb[:, SKELETON.index("L_Ankle")]
    ground = terrain_height(sc.terrain, ankle[:, 0], ankle[:, 1])
    assert ground[0] == 0.0 and ground[-1] == pytest.approx(0.15)  # from the road up onto the sidewalk
    assert np.all(ankle[:, 2] - ground > -0.02)
