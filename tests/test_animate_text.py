"""`pacerplus animate --text`: the grammar's mapping onto the spec, its refusals, the adapter point, the CLI."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from pacerplus.animate.spec import parse_spec
from pacerplus.animate.text import scene_option, text_to_spec
from pacerplus.core.errors import InputError
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.pipeline.cli import main

ISSUE = ("ped_3 waves with the right hand from 2 s to 4 s; a new pedestrian walks from (0, 0) to (10, 2) at 1.2 m/s "
         "talking on the phone")


def test_the_issue_sentence_maps_to_the_spec() -> None:
    spec = text_to_spec(ISSUE, {"flat": True})
    assert spec["pedestrians"][0] == {"from": "ped_3", "content": [{"motion": "wave_right", "start": 2.0, "duration": 2.0}]}
    new = spec["pedestrians"][1]
    assert new["path"] == [[0.0, 0.0], [10.0, 2.0]] and new["speed"] == 1.2 and new["id"] == "new_1"
    assert new["duration"] == pytest.approx(np.hypot(10, 2) / 1.2 + 1.0, abs=0.01)
    assert new["content"] == [{"motion": "phone_call_right", "start": 0.0, "duration": new["duration"]}]
    parsed = parse_spec(spec, Path("text"))  # valid against the schema, parts from the gestures
    assert parsed.pedestrians[0].content[0].joints[1] == "R_Shoulder"


def test_hands_windows_and_several_actions() -> None:
    p = text_to_spec("ped_1 points with the left arm and looks around from 1 to 3 s", {"flat": True})["pedestrians"][0]
    assert [c["motion"] for c in p["content"]] == ["point_left", "look_around"]
    assert all(c["start"] == 1.0 and c["duration"] == 2.0 for c in p["content"])


@pytest.mark.parametrize("text, expected", [
    ("ped_3 dances from 1 s to 2 s", "unknown word 'dances'; actions: 'waves'"),
    ("ped_3 waves", "give the window ('from A s to B s') for ped_3's content"),
    ("a new pedestrian waves from 1 s to 2 s", "a new pedestrian needs 'walks from (X, Y) to (X, Y)'"),
    ("ped_3 walks from (0, 0) to (1, 1)", "ped_3 walks its own path"),
    ("ped_3 looks around with the left hand from 1 s to 2 s", "needs a one-handed action"),
    ("ped_3 waves from 4 s to 2 s", "ends (2 s) before it starts (4 s)"),
    ("  ;  ", "--text: empty"),
])
def test_refusals_name_what_is_known(text: str, expected: str) -> None:
    with pytest.raises(InputError, match=None) as exc:
        text_to_spec(text, {"flat": True})
    assert expected in str(exc.value) and "\n" not in str(exc.value)


def test_an_adapter_turns_an_unknown_action_into_a_motion_file(tmp_path: Path) -> None:
    asked = []

    def adapter(phrase: str, seconds: float) -> Path:
        asked.append((phrase, seconds))
        return tmp_path / "dance.bvh"

    p = text_to_spec("ped_3 dances wildly from 1 s to 2.5 s", {"flat": True}, adapter)["pedestrians"][0]
    assert asked == [("dances wildly", 1.5)]
    assert p["content"] == [{"motion": str(tmp_path / "dance.bvh"), "start": 1.0, "duration": 1.5}]


def test_scene_option() -> None:
    assert scene_option("flat") == {"flat": True}
    assert scene_option("preset:demo") == {"preset": {"name": "demo"}}
    assert scene_option("run:RUN:seg") == {"run": {"dir": "RUN", "segment": "seg"}}
    with pytest.raises(InputError, match="expected flat, preset:NAME"):
        scene_option("street")


def test_cli_text_runs_and_writes_the_spec_it_parsed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "tiny.yaml").write_text("simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n")
    out = tmp_path / "out"
    text = "a new pedestrian walks from (0, 0) to (0.6, 0) at 1.2 m/s waving with the left hand from 0.2 s to 1 s"
    assert main(["animate", "--text", text, "--out", str(out), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml"),
                 "--no-video"]) == 0
    spec = yaml.safe_load((out / "spec.yaml").read_text())
    assert spec["pedestrians"][0]["content"][0]["motion"] == "wave_left"
    m = json.loads((out / "animate.json").read_text())["pedestrians"][0]
    assert m["id"] == "new_0" and m["content"][0]["parts"] == "L_Thorax,L_Shoulder,L_Elbow,L_Wrist,L_Hand"
    capsys.readouterr()
    assert main(["animate", "--text", "ped_0 dances from 1 s to 2 s", "--out", str(tmp_path / "o2")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "unknown word 'dances'" in err[0] and not (tmp_path / "o2").exists()
    assert main(["animate", str(tmp_path / "x.yaml"), "--text", "ped_0 waves", "--out", str(tmp_path / "o3")]) == 2
