"""BVH import (issue 25 item 1): each fixture structure under tests/data/bvh, the name map / unit / up
axis it is detected as, dropped and filled joints, an upright body of our size, known rotations in
CMU's ZYX order through zero-offset joints, channel order and subsets, the Frames header, the
--bvh-scale / --bvh-up / --name-map overrides, and every malformed file as one line (docs/motion_formats.md)."""

from __future__ import annotations

import logging
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.errors import InputError
from pacerplus.core.rotations import to_scipy
from pacerplus.motion.bvh import load_bvh
from pacerplus.motion.bvh_parse import Bvh, parse_bvh
from pacerplus.motion.clip import MotionClip
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.track import read_motion

DATA = Path(__file__).parent / "data" / "bvh"
PACERPLUS = Path(sys.executable).parent / "pacerplus"
J = SKELETON.index
REST = SKELETON.rest_positions()
OUR_LEG = np.mean([np.linalg.norm(REST[J(s + "Knee")] - REST[J(s + "Hip")]) + np.linalg.norm(REST[J(s + "Ankle")] - REST[J(s + "Knee")])
                   for s in ("L_", "R_")])

# fixture: (name map, unit, up axis, leg hip -> knee -> ankle in file units from its OFFSETs (both sides'
# mean), the root's height in file units on frame 0, dropped BVH joints, filled joints of ours)
FIXTURES = {
    "blender_rigify_zup_m": ("blender", "m", "+z", 0.4201 + 0.4305, 1.0, ["spine.005", "pelvis.L", "pelvis.R"], []),
    "classic_3channel": ("mixamo", "inch", "+y", 18.34 + 17.37, 37.0, [], ["L_Toe", "R_Toe", "Torso", "Spine", "L_Hand", "R_Hand"]),
    "cmu_cgspeed": ("cmu", "cmu", "+y", (7.5937 + 7.2872 + 7.5873 + 7.2154) / 2, 16.5,
                    ["LHipJoint", "RHipJoint", "Neck1", "LeftFingerBase", "LThumb", "RightFingerBase", "RThumb"], []),
    "extra_fingers": ("mixamo", "cm", "+y", 84.0, 98.0, None, []),  # dropped: the 28 finger joints (own test)
    "missing_joints": ("mixamo", "cm", "+y", 83.0, 96.0, [],
                       ["L_Toe", "R_Toe", "Spine", "Chest", "Neck", "L_Thorax", "L_Hand", "R_Thorax", "R_Hand"]),
    "mixamo_cm": ("mixamo", "cm", "+y", 84.8, 97.0, ["mixamorig:HeadTop_End", "mixamorig:LeftToe_End", "mixamorig:RightToe_End"], []),
    "truebones_biped_inch": ("truebones", "inch", "+y", 16.6 + 16.8, 37.5, ["Bip01", "Bip01 HeadNub"], []),
}
UNIT_M = {"m": 1.0, "cm": 0.01, "inch": 0.0254, "cmu": 0.0254 / 0.45}


def _load(name: str, **kw) -> MotionClip:
    return load_bvh(DATA / f"{name}.bvh", fps=None, **kw)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(_unit(a) @ _unit(b), -1.0, 1.0))))


def _with_motion(text: str, rows: np.ndarray, frames: int | None = None) -> str:
    """The hierarchy of `text` with these motion rows (and a `Frames:` header of `frames`, default len(rows))."""
    head = text[: text.index("MOTION")]
    n = len(rows) if frames is None else frames
    return head + f"MOTION\nFrames: {n}\nFrame Time: 0.0333333\n" + "\n".join(" ".join(f"{v:.10g}" for v in r) for r in rows) + "\n"


def _rot(axis: str, deg: float) -> np.ndarray:
    """The rotation matrix about one coordinate axis (right-handed), written out (not scipy)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return {"X": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "Y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "Z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def _y_up_to_ours(v: np.ndarray) -> np.ndarray:
    """A y-up file's axes (x left, y up, z forward: CMU, Mixamo) in ours (x forward, y left, z up)."""
    return np.array([v[2], v[0], v[1]])


# -- every fixture -------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_each_fixture_is_detected_as_what_it_is(name: str) -> None:
    map_name, unit, up, _, _, dropped, filled = FIXTURES[name]
    clip = _load(name)
    m = clip.meta
    assert (m["bvh_map"], m["bvh_unit"], m["bvh_up"], m["bvh_up_from"]) == (map_name, unit, up, "rest pose")
    assert m["bvh_unit_m"] == pytest.approx(UNIT_M[unit])
    if dropped is not None:
        assert m["bvh_dropped"] == dropped
    assert m["bvh_filled"] == filled
    assert clip.num_frames == len(parse_bvh((DATA / f"{name}.bvh").read_text()).motion)


@pytest.mark.parametrize("name", sorted(FIXTURES))
def test_each_fixture_is_an_upright_body_of_our_size_facing_forward(name: str) -> None:
    _, unit, _, leg, root_height, _, _ = FIXTURES[name]
    clip = _load(name)
    m = clip.meta
    assert m["bvh_leg_m"] == pytest.approx(leg * UNIT_M[unit], rel=1e-3)  # the file's leg in metres
    assert leg * m["bvh_scale"] == pytest.approx(OUR_LEG, rel=1e-3)  # scaled onto our body
    assert clip.root_pos[0, 2] == pytest.approx(root_height * m["bvh_scale"], rel=1e-6)
    pos, _ = clip.fk()
    p = pos[0]
    z = {n: p[J(n)][2] for n in SKELETON.names}
    assert z["Head"] > z["Neck"] > z["Pelvis"] > 0.6
    for s in ("L_", "R_"):
        assert z["Pelvis"] > z[s + "Knee"] > z[s + "Ankle"]
        assert -0.1 < z[s + "Ankle"] < 0.15, f"{s}Ankle {z[s + 'Ankle']:.3f} m: the feet are not near the floor"
        assert p[J(s + "Toe")][0] > p[J(s + "Ankle")][0]  # toes forward (+x)
    assert p[J("L_Hip")][1] > 0 > p[J("R_Hip")][1]  # left is +y
    assert p[J("L_Wrist")][1] > 0.15 and p[J("R_Wrist")][1] < -0.15  # each arm on its side
    arms_down = name == "classic_3channel"  # the others are in a T-pose
    for s in ("L_", "R_"):
        drop = p[J(s + "Shoulder")][2] - p[J(s + "Wrist")][2]
        assert drop > 0.4 if arms_down else abs(drop) < 0.05


def test_the_moving_fixtures_move_forward() -> None:
    for name in ("blender_rigify_zup_m", "cmu_cgspeed", "mixamo_cm", "truebones_biped_inch"):
        root = _load(name).root_pos
        assert np.all(np.diff(root[:, 0]) > 0.01), name  # forward is +x
        assert np.ptp(root[:, 1]) < 1e-9 and np.ptp(root[:, 2]) < 1e-9, name  # straight and level


def test_extra_fingers_are_dropped_and_do_not_move_the_body() -> None:
    clip = _load("extra_fingers")
    dropped = clip.meta["bvh_dropped"]
    fingers = [f"Model_{side}Hand{f}{k}" for side in ("Left", "Right") for f in ("Thumb", "Index", "Middle", "Ring", "Pinky")
               for k in (1, 2, 3) if (f, k) != ("Middle", 1)]
    assert sorted(dropped) == sorted(fingers)  # Middle1 is our L_Hand / R_Hand
    # frame 1: every finger joint curls 60 deg (its Yrotation): the body does not move, our hands (Middle1) turn
    pos, _ = clip.fk()
    np.testing.assert_allclose(pos[1], pos[0], atol=1e-9)
    for hand in ("L_Hand", "R_Hand"):
        turn = to_scipy(clip.local_quat[1, J(hand)]) * to_scipy(clip.local_quat[0, J(hand)]).inv()
        assert np.degrees(turn.magnitude()) == pytest.approx(60.0, abs=1e-6)
    others = [j for j in range(SKELETON.num_joints) if SKELETON.names[j] not in ("L_Hand", "R_Hand")]
    np.testing.assert_allclose(clip.local_quat[1, others], clip.local_quat[0, others], atol=1e-12)


def test_missing_joints_keep_the_rest_pose_and_one_channel_joints_bend() -> None:
    clip = _load("missing_joints")
    for name in clip.meta["bvh_filled"]:
        np.testing.assert_allclose(np.abs(clip.local_quat[:, J(name), 0]), 1.0, atol=1e-12)  # identity (w, x, y, z)
    pos, _ = clip.fk()
    p = pos[1]  # LeftLeg `CHANNELS 1 Xrotation` 90, LeftForeArm `CHANNELS 1 Yrotation` -90
    thigh, shin = p[J("L_Knee")] - p[J("L_Hip")], p[J("L_Ankle")] - p[J("L_Knee")]
    assert _angle_deg(thigh, shin) == pytest.approx(90.0, abs=1e-6)
    assert _unit(shin) @ [-1, 0, 0] > 0.99  # the shin points back: a knee, not a hyperextension
    forearm = p[J("L_Wrist")] - p[J("L_Elbow")]
    assert _unit(forearm) @ [1, 0, 0] > 0.99  # the T-pose forearm turned -90 deg about y (up) points forward
    assert _angle_deg(pos[0][J("R_Wrist")] - pos[0][J("R_Elbow")], p[J("R_Wrist")] - p[J("R_Elbow")]) < 1e-6


def test_a_user_name_map_reads_a_renamed_file_as_the_original(tmp_path: Path) -> None:
    text = (DATA / "classic_3channel.bvh").read_text()
    renamed = tmp_path / "renamed.bvh"
    renamed.write_text(text.replace("Left", "Gauche").replace("Right", "Droite"))
    with pytest.raises(InputError, match=r"renamed.bvh: only \d+ of the BVH joints .* pass a name map"):
        load_bvh(renamed)
    table = {"Hips": "Pelvis", "Chest": "Chest", "Neck": "Neck", "Head": "Head"}
    for fr, S in (("Gauche", "L_"), ("Droite", "R_")):
        table |= {f"{fr}Collar": S + "Thorax", f"{fr}UpArm": S + "Shoulder", f"{fr}LowArm": S + "Elbow", f"{fr}Hand": S + "Wrist",
                  f"{fr}UpLeg": S + "Hip", f"{fr}LowLeg": S + "Knee", f"{fr}Foot": S + "Ankle"}
    user = tmp_path / "map.yaml"
    user.write_text("".join(f"{k}: {v}\n" for k, v in table.items()) + "Unused: null\n")
    clip = load_bvh(renamed, name_map=str(user), fps=None)
    ref = _load("classic_3channel")
    assert clip.meta["bvh_map"] == "user" and clip.meta["bvh_filled"] == ref.meta["bvh_filled"]
    np.testing.assert_allclose(clip.fk()[0], ref.fk()[0], atol=1e-9)


# -- rotations ---------------------------------------------------------------------------------------

def test_cmu_zyx_rotations_through_zero_offset_joints_are_exact(tmp_path: Path) -> None:
    """cmu_cgspeed's hierarchy (LHipJoint, LowerBack, Spine1, Neck1 with zero offsets; `Zrotation
    Yrotation Xrotation`) with known angles: the bones point where R = Rz Ry Rx (matrices written out)
    takes them, a rotation on the dropped zero-offset LHipJoint reaching the thigh below it."""
    text = (DATA / "cmu_cgspeed.bvh").read_text()
    bvh = parse_bvh(text)
    col = {(bvh.joints[i].name, "XYZ"[axis]): c for i, c, kind, axis in bvh.columns() if kind == "rotation"}
    row = np.zeros(len(bvh.columns()))
    row[1] = 16.5  # Yposition
    angles = {"LHipJoint": (10.0, -15.0, 20.0), "LeftUpLeg": (30.0, -20.0, 40.0), "LeftLeg": (0.0, 0.0, 50.0),
              "Neck1": (-25.0, 35.0, 15.0)}  # (Z, Y, X) degrees
    for joint, zyx in angles.items():
        for axis, deg in zip("ZYX", zyx):
            row[col[joint, axis]] = deg
    path = tmp_path / "cmu_known.bvh"
    rest = np.zeros_like(row)
    rest[1] = 16.5
    path.write_text(_with_motion(text, np.stack([rest, row])))
    clip = load_bvh(path, fps=None)
    pos, _ = clip.fk()
    p = pos[1]

    def R(joint: str) -> np.ndarray:
        z, y, x = angles[joint]
        return _rot("Z", z) @ _rot("Y", y) @ _rot("X", x)

    off = {j.name: j.offset for j in bvh.joints}
    thigh = R("LHipJoint") @ R("LeftUpLeg") @ off["LeftLeg"]
    shin = R("LHipJoint") @ R("LeftUpLeg") @ R("LeftLeg") @ off["LeftFoot"]
    head = R("Neck1") @ off["Head"]  # LowerBack, Spine, Spine1, Neck unrotated
    np.testing.assert_allclose(_unit(p[J("L_Knee")] - p[J("L_Hip")]), _unit(_y_up_to_ours(thigh)), atol=1e-6)
    np.testing.assert_allclose(_unit(p[J("L_Ankle")] - p[J("L_Knee")]), _unit(_y_up_to_ours(shin)), atol=1e-6)
    np.testing.assert_allclose(_unit(p[J("Head")] - p[J("Neck")]), _unit(_y_up_to_ours(head)), atol=1e-6)
    # the fixture's own knee: LeftLeg Xrotation 45 then 90 (about the file's x, across a leg that slants
    # inwards, so the knee closes by a little less), bending back
    pos, _ = _load("cmu_cgspeed").fk()
    for k, deg in ((1, 45.0), (2, 90.0)):
        thigh, shin = pos[k, J("L_Knee")] - pos[k, J("L_Hip")], pos[k, J("L_Ankle")] - pos[k, J("L_Knee")]
        assert _angle_deg(thigh, shin) == pytest.approx(_angle_deg(off["LeftLeg"], _rot("X", deg) @ off["LeftFoot"]), abs=1e-6)
        np.testing.assert_allclose(_unit(shin), _unit(_y_up_to_ours(_rot("X", deg) @ off["LeftFoot"])), atol=1e-6)
        assert _unit(shin)[0] < -0.6


def test_the_classic_file_turns_90_degrees_left_about_up() -> None:
    q = _load("classic_3channel").local_quat  # frame 2: Hips Yrotation 90 (channels Zrotation Xrotation Yrotation)
    turn = to_scipy(q[2, 0]) * to_scipy(q[0, 0]).inv()
    np.testing.assert_allclose(turn.as_rotvec().ravel(), [0.0, 0.0, np.pi / 2], atol=1e-9)


def _write_bvh(bvh: Bvh, rot_order: str, pos_order: str, rot: Rotation, root: np.ndarray, x_only: frozenset[str] = frozenset()) -> str:
    """bvh's hierarchy, every joint's rotation channels in `rot_order` (the root's positions in
    `pos_order`), holding `rot` (T x J rotations, frame-major) and the root path `root` [T, 3];
    the joints in `x_only` get just an Xrotation channel."""
    lines = ["HIERARCHY"]
    kids: dict[int, list[int]] = {}
    for i, j in enumerate(bvh.joints):
        kids.setdefault(j.parent, []).append(i)
    channels: list[list[tuple[str, str]]] = []

    def emit(i: int, depth: int) -> None:
        j, ind = bvh.joints[i], "  " * depth
        ch = [(a, "position") for a in pos_order] if j.parent < 0 else []
        ch += [(a, "rotation") for a in rot_order if not (j.name in x_only and a != "X")]
        channels.append(ch)
        lines.extend([f"{ind}{'ROOT' if j.parent < 0 else 'JOINT'} {j.name}", f"{ind}{{", f"{ind}  OFFSET {' '.join(map(str, j.offset))}",
                      f"{ind}  CHANNELS {len(ch)} {' '.join(a + kind for a, kind in ch)}"])
        for c in kids.get(i, []):
            emit(c, depth + 1)
        if j.end_site is not None:
            lines.extend([f"{ind}  End Site", f"{ind}  {{", f"{ind}    OFFSET {' '.join(map(str, j.end_site))}", f"{ind}  }}"])
        lines.append(f"{ind}}}")

    emit(0, 0)
    lines += ["MOTION", f"Frames: {len(root)}", "Frame Time: 0.0333333"]
    for k in range(len(root)):
        vals = []
        for i, ch in enumerate(channels):
            e = dict(zip(rot_order, rot[k * len(bvh.joints) + i].as_euler(rot_order, degrees=True)))
            vals += [root[k]["XYZ".index(a)] if kind == "position" else e[a] for a, kind in ch]
        lines.append(" ".join(f"{v:.15g}" for v in vals))
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("rot_order, pos_order", [("ZYX", "ZXY"), ("YXZ", "YZX"), ("ZXY", "XYZ"), ("YZX", "ZYX"), ("XZY", "XYZ")])
def test_any_channel_order_gives_the_same_joint_positions(tmp_path: Path, rot_order: str, pos_order: str) -> None:
    bvh = parse_bvh((DATA / "mixamo_cm.bvh").read_text())
    rng = np.random.default_rng(0)
    T, n = 3, len(bvh.joints)
    rot = Rotation.from_rotvec(rng.normal(scale=0.5, size=(T * n, 3)))
    root = np.array([[1.0, 97.0, 2.0], [3.0, 96.0, 8.0], [5.0, 98.0, 14.0]])
    ref, other = tmp_path / "xyz.bvh", tmp_path / f"{rot_order.lower()}.bvh"
    ref.write_text(_write_bvh(bvh, "XYZ", "XYZ", rot, root))
    other.write_text(_write_bvh(bvh, rot_order, pos_order, rot, root))
    a, b = load_bvh(ref, fps=None), load_bvh(other, fps=None)
    np.testing.assert_allclose(b.fk()[0], a.fk()[0], atol=1e-6)
    np.testing.assert_allclose(b.root_pos, a.root_pos, atol=1e-9)
    assert np.ptp(a.fk()[0][:, J("L_Wrist")], axis=0).max() > 0.05  # the pose does change over the frames


def test_a_rotation_channel_subset_is_the_full_set_with_zeros(tmp_path: Path) -> None:
    bvh = parse_bvh((DATA / "mixamo_cm.bvh").read_text())
    T, n = 2, len(bvh.joints)
    knees = frozenset({"mixamorig:LeftLeg", "mixamorig:RightLeg", "mixamorig:LeftForeArm"})
    rv = np.zeros((T, n, 3))
    rv[1, [i for i, j in enumerate(bvh.joints) if j.name in knees], 0] = np.radians(70.0)  # about X only
    rot = Rotation.from_rotvec(rv.reshape(-1, 3))
    root = np.array([[0.0, 97.0, 0.0], [0.0, 97.0, 5.0]])
    full, subset = tmp_path / "full.bvh", tmp_path / "subset.bvh"
    full.write_text(_write_bvh(bvh, "ZXY", "XYZ", rot, root))
    subset.write_text(_write_bvh(bvh, "ZXY", "XYZ", rot, root, x_only=knees))
    assert "CHANNELS 1 Xrotation" in subset.read_text()
    np.testing.assert_allclose(load_bvh(subset, fps=None).fk()[0], load_bvh(full, fps=None).fk()[0], atol=1e-9)


# -- the Frames header --------------------------------------------------------------------------------

@pytest.mark.parametrize("header", [4, 6])
def test_a_frames_header_off_by_one_warns_and_reads_every_data_line(tmp_path: Path, caplog: pytest.LogCaptureFixture,
                                                                   header: int) -> None:
    text = (DATA / "mixamo_cm.bvh").read_text()
    rows = parse_bvh(text).motion  # 5 data lines
    path = tmp_path / "short_header.bvh"
    path.write_text(_with_motion(text, rows, frames=header))
    frames_line = path.read_text().splitlines().index(f"Frames: {header}") + 1
    with caplog.at_level(logging.WARNING, logger="pacerplus.motion"):
        clip = load_bvh(path, fps=None)
    assert clip.num_frames == 5
    np.testing.assert_allclose(clip.root_pos, _load("mixamo_cm").root_pos, atol=1e-9)
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert warnings == [f"{path}:{frames_line}: the header says Frames: {header} but 5 motion lines follow; reading the 5 lines"]


def test_a_matching_frames_header_does_not_warn(caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level(logging.WARNING, logger="pacerplus.motion"):
        _load("mixamo_cm")
    assert not [r for r in caplog.records if r.levelno >= logging.WARNING]


@pytest.mark.parametrize("frame_time, fps, frames_at_30", [("0.0083333", 120.0, 31), ("0.0333333", 30.0, 121), ("0.0333667", 1 / 0.0333667, 121)])
def test_a_short_printed_frame_time_is_the_whole_rate_and_no_frame_is_lost(tmp_path: Path, frame_time: str, fps: float,
                                                                          frames_at_30: int) -> None:
    text = (DATA / "cmu_cgspeed.bvh").read_text()
    rows = np.repeat(parse_bvh(text).motion[:1], 121, axis=0)
    rows[:, 2] = np.arange(121)  # walking along z
    path = tmp_path / "rate.bvh"
    path.write_text(_with_motion(text, rows).replace("Frame Time: 0.0333333", f"Frame Time: {frame_time}"))
    assert load_bvh(path, fps=None).fps == pytest.approx(fps, rel=1e-12)  # 120 and 30 exactly; 29.97 Hz stays
    clip = load_bvh(path)  # 30 Hz
    assert clip.num_frames == frames_at_30 and clip.fps == 30.0


# -- overrides -----------------------------------------------------------------------------------------

def test_bvh_scale_sets_the_unit_and_the_reported_sizes_not_the_fitted_motion() -> None:
    auto = _load("mixamo_cm")
    for scale, name, unit_m in (("inch", "inch", 0.0254), ("0.01", "cm", 0.01), (0.02, "0.02 m", 0.02), ("m", "m", 1.0)):
        clip = _load("mixamo_cm", scale=scale)
        m = clip.meta
        assert (m["bvh_unit"], m["bvh_unit_m"]) == (name, pytest.approx(unit_m))
        assert m["bvh_leg_m"] == pytest.approx(84.8 * unit_m)
        assert m["bvh_bone_lengths_m"]["L_Knee"] == pytest.approx(42.3 * unit_m, rel=1e-5)
        assert m["bvh_scale"] == pytest.approx(auto.meta["bvh_scale"])  # the root is always fitted to our body
        np.testing.assert_allclose(clip.root_pos, auto.root_pos, atol=1e-12)


@pytest.mark.parametrize("name, up, head_minus_pelvis", [
    ("mixamo_cm", "y", (0.5, 1.0)), ("mixamo_cm", "-y", (-1.0, -0.5)), ("mixamo_cm", "z", (-0.1, 0.1)),
    ("blender_rigify_zup_m", "z", (0.5, 1.0)), ("blender_rigify_zup_m", "y", (-0.1, 0.1)), ("blender_rigify_zup_m", "-z", (-1.0, -0.5)),
])
def test_bvh_up_overrides_the_detected_axis(name: str, up: str, head_minus_pelvis: tuple[float, float]) -> None:
    clip = _load(name, up=up)
    assert clip.meta["bvh_up"] == "+-"[up.startswith("-")] + up[-1] and clip.meta["bvh_up_from"] == "given"
    p = clip.fk()[0][0]
    lo, hi = head_minus_pelvis
    assert lo < p[J("Head"), 2] - p[J("Pelvis"), 2] < hi
    if clip.meta["bvh_up"] == _load(name).meta["bvh_up"]:
        np.testing.assert_allclose(clip.fk()[0], _load(name).fk()[0], atol=1e-12)
    assert _load(name, up="auto").meta["bvh_up_from"] == "rest pose"


def test_the_cli_passes_the_bvh_options(tmp_path: Path) -> None:
    out = tmp_path / "out.npz"
    assert main(["motion", "convert", str(DATA / "mixamo_cm.bvh"), "-o", str(out), "--bvh-scale", "inch", "--bvh-up=-y",
                 "--name-map", "mixamo"]) == 0
    m = MotionClip.load(out).meta
    assert (m["bvh_unit"], m["bvh_up"], m["bvh_up_from"], m["bvh_map"]) == ("inch", "-y", "given", "mixamo")
    clip = read_motion(DATA / "truebones_biped_inch.bvh", name_map="truebones", bvh_scale="cm", bvh_up="auto")  # `track`'s reader
    assert (clip.meta["bvh_unit"], clip.meta["bvh_up"], clip.meta["bvh_map"]) == ("cm", "+y", "truebones")


# -- malformed files and bad options: one line --------------------------------------------------------

N_CH = sum(len(j.channels) for j in parse_bvh((DATA / "mixamo_cm.bvh").read_text()).joints)


def _mixamo_lines() -> list[str]:
    return (DATA / "mixamo_cm.bvh").read_text().splitlines()


def _edit(find: str, replace: str, nth: int = 0) -> tuple[str, int]:
    """mixamo_cm.bvh with the nth line starting (stripped) with `find` replaced; (text, that line's number)."""
    lines = _mixamo_lines()
    hits = [k for k, line in enumerate(lines) if line.strip().startswith(find)]
    k = hits[nth]
    lines[k] = lines[k][: len(lines[k]) - len(lines[k].lstrip())] + replace
    return "\n".join(lines) + "\n", k + 1


def _data_line(n: int) -> int:
    """The line number of mixamo_cm.bvh's nth motion data line (0-based)."""
    return _mixamo_lines().index("MOTION") + 4 + n


def _drop_last_value(n: int) -> str:
    lines = _mixamo_lines()
    k = _data_line(n) - 1
    lines[k] = " ".join(lines[k].split()[:-1])
    return "\n".join(lines) + "\n"


def _bad_value(n: int, value: str = "1.2.3") -> str:
    lines = _mixamo_lines()
    k = _data_line(n) - 1
    vals = lines[k].split()
    vals[7] = value
    lines[k] = " ".join(vals)
    return "\n".join(lines) + "\n"


def _unbalanced(extra: bool) -> tuple[str, int]:
    lines = _mixamo_lines()
    motion = lines.index("MOTION")
    if extra:
        lines.insert(motion, "}")
        return "\n".join(lines) + "\n", motion + 1
    del lines[motion - 1]  # the ROOT's closing brace
    return "\n".join(lines) + "\n", motion  # MOTION moved up one line


MALFORMED = {
    "no_hierarchy": (lambda: ("\n".join(_mixamo_lines()[1:]) + "\n", 1), "not a BVH file: expected 'HIERARCHY', found 'ROOT'"),
    "bad_offset": (lambda: _edit("OFFSET", "OFFSET 8.2 abc 0", 1), "OFFSET value 'abc' is not a number"),
    "bad_value": (lambda: (_bad_value(2), _data_line(2)), "value '1.2.3' is not a number"),
    "nan_value": (lambda: (_bad_value(4, "nan"), _data_line(4)), "value 'nan' is not a finite number"),
    "short_motion_line": (lambda: (_drop_last_value(3), _data_line(3)), f"motion line has {N_CH - 1} values, expected {N_CH}"),
    "unknown_channel": (lambda: _edit("CHANNELS", "CHANNELS 3 Zrotation Wrotation Yrotation", 2), "'Wrotation' is not a channel name"),
    "missing_brace": (lambda: _unbalanced(False), "missing '}': JOINT"),
    "extra_brace": (lambda: _unbalanced(True), "'}' without a matching '{'"),
    "channel_count": (lambda: _edit("CHANNELS", "CHANNELS 3 Zrotation Xrotation", 4), "CHANNELS says 3 but lists 2 channel names"),
    "no_frames": (lambda: _edit("Frames:", "Frames: many"), "Frames value 'many' is not a whole number"),
    "empty": (lambda: ("", 1), "empty file"),
    "blank": (lambda: ("\n \n\t\n", 1), "empty file"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_a_malformed_file_is_one_line_naming_the_file_and_the_line(tmp_path: Path, case: str) -> None:
    make, what = MALFORMED[case]
    text, line = make()
    path = tmp_path / f"{case}.bvh"
    path.write_text(text)
    with pytest.raises(InputError) as e:
        load_bvh(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}:{line}: ") and what in msg, msg


def test_binary_garbage_is_one_line(tmp_path: Path) -> None:
    path = tmp_path / "garbage.bvh"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(InputError) as e:
        load_bvh(path)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}:") and "not a BVH file" in msg, msg


@pytest.mark.parametrize("kw, what", [
    ({"name_map": "nope"}, "unknown name map 'nope'; expected one of ours, mixamo, cmu, truebones, blender, daz"),
    ({"scale": "furlong"}, "unknown BVH scale 'furlong'"),
    ({"scale": "-2"}, "the BVH scale must be > 0"),
    ({"scale": 0.0}, "the BVH scale must be > 0"),
    ({"scale": "nan"}, "the BVH scale must be > 0"),
    ({"up": "w"}, "unknown up axis 'w'"),
])
def test_a_bad_option_is_one_line_naming_the_file(kw: dict, what: str) -> None:
    path = DATA / "mixamo_cm.bvh"
    with pytest.raises(InputError) as e:
        load_bvh(path, **kw)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(f"{path}: ") and what in msg, msg


def test_a_name_map_file_naming_no_joint_of_ours_is_one_line(tmp_path: Path) -> None:
    user = tmp_path / "map.yaml"
    user.write_text("mixamorig:Hips: Wing\n")
    with pytest.raises(InputError, match=r"mixamo_cm.bvh: name map: 'Wing' \(for 'mixamorig:Hips'\) is not one of our joints"):
        load_bvh(DATA / "mixamo_cm.bvh", name_map=str(user))
    user.write_text("- a list\n")
    with pytest.raises(InputError, match=r"map.yaml: a name map is a mapping"):
        load_bvh(DATA / "mixamo_cm.bvh", name_map=str(user))


@pytest.mark.parametrize("args, what", [
    ([], "bad.bvh:"),
    (["--bvh-scale", "furlong"], "unknown BVH scale 'furlong'"),
    (["--bvh-up", "w"], "unknown up axis 'w'"),
    (["--name-map", "nope"], "unknown name map 'nope'"),
])
def test_the_cli_says_one_line_and_no_traceback(tmp_path: Path, args: list[str], what: str) -> None:
    bad = tmp_path / "bad.bvh"
    bad.write_text(_drop_last_value(1) if not args else (DATA / "mixamo_cm.bvh").read_text())
    out = tmp_path / "out.npz"
    r = subprocess.run([str(PACERPLUS), "motion", "convert", str(bad), "-o", str(out), *args], capture_output=True, text=True,
                       timeout=120)
    err = r.stderr.strip()
    assert r.returncode == 3 and len(err.splitlines()) == 1 and "Traceback" not in r.stderr, r.stderr
    assert err.startswith(f"pacerplus motion: error: {bad}") and what in err and not out.exists()


def test_track_says_one_line_for_a_bad_bvh_option(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    rc = main(["track", str(DATA / "mixamo_cm.bvh"), "--out", str(tmp_path / "out"), "--no-video", "--bvh-scale", "furlong"])
    err = capsys.readouterr().err.strip()
    assert rc == 3 and len(err.splitlines()) == 1 and "unknown BVH scale 'furlong'" in err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
