"""`pacerplus animate`: content splicing (windows, blends, heading, loop), the mask, the spec's parsing and
every refusal (one stderr line, nothing written)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.animate.content import content_mask, splice, window_frames
from pacerplus.animate.spec import Content, load_spec, part_joints
from pacerplus.body.skeleton import SKELETON, body_parts
from pacerplus.core.errors import InputError
from pacerplus.core.rotations import quat_mul, quat_inv, to_rotvec, yaw_of, yaw_quat
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.gestures import GESTURES
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.pipeline.cli import main

ARM = body_parts()["right_arm"]


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.linalg.norm(to_rotvec(quat_mul(quat_inv(a), b)), axis=-1)


@pytest.fixture(scope="module")
def walk() -> MotionClip:
    return generate(PedestrianSpec(path=[(0.0, 0.0), (8.0, 0.0)], speed=1.2, duration=2.0, seed=0))


def _wave(start: float = 0.5, duration: float = 1.0, blend: float = 0.2) -> Content:
    return Content("wave_right", None, "right_arm", ARM, start, duration, blend)


def test_splice_puts_the_gesture_on_its_joints_inside_the_window_only(walk: MotionClip) -> None:
    item = _wave()
    out = splice(walk, [item])
    times = walk.times - walk.t0
    arm = SKELETON.indices(list(ARM))
    inside = window_frames(times, item)
    assert inside[0] == 15 and len(inside) == 30  # [0.5, 1.5) at 30 Hz
    outside = np.setdiff1d(np.arange(walk.num_frames), inside)
    np.testing.assert_allclose(out.local_quat[outside], walk.local_quat[outside], atol=1e-9)
    others = [j for j in range(24) if j not in arm]
    np.testing.assert_allclose(out.local_quat[:, others], walk.local_quat[:, others], atol=1e-9)
    np.testing.assert_array_equal(out.root_pos, walk.root_pos)
    # full weight between the ramps: the gesture's own pose (time from the window start)
    full = inside[(times[inside] >= 0.5 + 0.2) & (times[inside] <= 1.5 - 0.2)]
    pose = GESTURES["wave_right"]((full - inside[0]) / 30.0, "R", {})
    for j in arm:
        assert _angle(out.local_quat[full, j], pose[j]).max() < 1e-6
    # the ramp: part of the way from the walk's rotation to the gesture's
    k = inside[2]
    j = SKELETON.index("R_Shoulder")
    whole = _angle(walk.local_quat[k, j], GESTURES["wave_right"](np.array([2 / 30.0]), "R", {})[j][0])
    part = _angle(walk.local_quat[k, j], out.local_quat[k, j])
    assert 0.01 * whole < part < 0.5 * whole


def test_content_mask_tracks_the_content_joints_in_the_window_and_keeps_the_rest(walk: MotionClip) -> None:
    base = np.zeros((walk.num_frames, 24), bool)
    base[:, 0] = True
    item = _wave()
    mask = content_mask(base, walk.times - walk.t0, [item])
    arm = SKELETON.indices(list(ARM))
    inside = window_frames(walk.times - walk.t0, item)
    assert mask[np.ix_(inside, arm)].all()
    assert mask.sum() == base.sum() + len(inside) * len(arm)
    assert mask[:, 0].all()


def test_a_file_source_is_turned_into_the_base_heading_and_loops_or_holds(tmp_path: Path) -> None:
    base = generate(PedestrianSpec(path=[(0.0, 0.0), (0.0, 8.0)], speed=1.2, duration=2.0, seed=0))  # heading +y
    rng = np.random.default_rng(0)
    lq = np.tile(np.array([1.0, 0, 0, 0]), (10, 24, 1))
    lq[:, SKELETON.index("R_Elbow")] = yaw_quat(np.linspace(0.0, 1.0, 10) + 0.1 * rng.random(10))
    src = MotionClip(np.tile([0.0, 0.0, 0.9], (10, 1)), lq)  # faces +x
    src.save(tmp_path / "src.npz")
    whole = tuple(SKELETON.names)
    for loop in (True, False):
        item = Content("src.npz", tmp_path / "src.npz", "whole", whole, 0.5, 25 / 30.0, 0.0, loop)
        out = splice(base, [item])
        k = window_frames(base.times - base.t0, item)
        assert abs(float(yaw_of(out.local_quat[k[1], 0])) - float(base.heading()[k[0]])) < 1e-6
        el = SKELETON.index("R_Elbow")
        again = 10 if loop else 9
        assert _angle(out.local_quat[k[24 if not loop else again], el], lq[again % 10 if loop else 9, el]) < 1e-6
        if loop:
            assert _angle(out.local_quat[k[10], el], lq[0, el]) < 1e-6


def test_part_joints_presets_and_joint_lists() -> None:
    assert part_joints("right_arm", "x") == ARM
    assert part_joints(["L_Elbow", "L_Wrist", "L_Elbow"], "x") == ("L_Elbow", "L_Wrist")
    assert len(part_joints("whole", "x")) == 24
    with pytest.raises(InputError, match="unknown part or joint 'R_Finger'"):
        part_joints(["R_Wrist", "R_Finger"], "x")


def test_spec_defaults(tmp_path: Path) -> None:
    (tmp_path / "s.yaml").write_text(
        "scene: {flat: true}\npedestrians:\n  - path: [[0, 0, 1], [6, 0, 4]]\n    content: [{motion: wave_left, start: 1, duration: 2}]\n")
    spec = load_spec(tmp_path / "s.yaml")
    p = spec.pedestrians[0]
    assert p.id == "new_0" and p.source is None and p.times == (1.0, 4.0)
    c = p.content[0]
    assert c.file is None and c.blend == 0.3 and not c.loop
    assert set(c.joints) == {"L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Hand"}  # the gesture's own joints


FLAT = "scene: {flat: true}\n"
DEMO = "scene: {preset: {name: demo}}\n"
WALK = "  - path: [[0, 0], [6, 0]]\n    duration: 2\n"


def _content(motion: str, extra: str = "") -> str:
    return f"    content: [{{motion: {motion}, start: 0.5, duration: 1{extra}}}]\n"


REFUSALS = {
    "off_terrain": (DEMO + "pedestrians:\n  - path: [[100, 0], [110, 0]]\n", "is off the terrain"),
    "time_outside": (FLAT + "pedestrians:\n" + WALK + "    content: [{motion: wave, start: 1.5, duration: 2}]\n",
                     "is outside the clip (0 to 2.00 s)"),
    "unknown_joint": (FLAT + "pedestrians:\n" + WALK + _content("wave", ", parts: [R_Wrist, R_Finger]"),
                      "unknown part or joint 'R_Finger'"),
    "unknown_gesture": (FLAT + "pedestrians:\n" + WALK + _content("jazz_hands"), "unknown gesture 'jazz_hands'; gestures: "),
    "unknown_pedestrian": (DEMO + "pedestrians:\n  - from: ped_99\n",
                           "unknown pedestrian 'ped_99'; the scene (synth_demo_demo_seed0) has: 'ped_legs', 'ped_wave'"),
    "flat_from": (FLAT + "pedestrians:\n  - from: ped_0\n", "has: none"),
    "unknown_format": (FLAT + "pedestrians:\n" + WALK + _content("clip.fbx"), "unknown motion format '.fbx'"),
    "missing_file": (FLAT + "pedestrians:\n" + WALK + _content("nowhere.bvh"), "nowhere.bvh not found"),
    "unreadable_file": (FLAT + "pedestrians:\n" + WALK + _content("bad.bvh"), "bad.bvh:3: missing '}'"),
    "from_and_path": (DEMO + "pedestrians:\n  - from: ped_legs\n    path: [[0, 0]]\n", "not both"),
    "unknown_key": (FLAT + "pedestrians:\n" + WALK + "    colour: red\n", "unknown key 'pedestrians.0.colour'"),
    "unknown_preset": ("scene: {preset: {name: nowhere}}\npedestrians:\n" + WALK, "unknown preset 'nowhere'"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_bad_input_is_one_line_and_nothing_written(case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text, expected = REFUSALS[case]
    (tmp_path / "clip.fbx").write_text("not a motion")
    (tmp_path / "bad.bvh").write_text("HIERARCHY\nROOT Hips\n{\n")
    spec = tmp_path / "spec.yaml"
    spec.write_text(text)
    out = tmp_path / "out"
    rc = main(["animate", str(spec), "--out", str(out), "--controller", "pd", "--no-video"])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc != 0
    assert len(err) == 1 and err[0].startswith("pacerplus animate: error: ") and expected in err[0], err
    assert not out.exists()
