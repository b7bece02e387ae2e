"""pacerplus import-video on short videos the test makes: a synthetic scenario's FRONT camera rendered at
30 fps (pacerplus.video.synthetic) and encoded with OpenCV, scored against its truth; resampling of
other frame rates; bad input as one line."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from pacerplus.video.source import LOG_HZ, open_source, ticks


def _frames(folder: Path, n: int, size=(320, 240)) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        img = np.full((size[1], size[0], 3), i * 7 % 255, np.uint8)
        cv2.imwrite(str(folder / f"f{i:04d}.png"), img)
    return folder


@pytest.mark.parametrize("fps, expect_ticks", [(10.0, 30), (60.0, 30), (30.0, 30)])
def test_resampling_onto_30_hz(tmp_path, fps, expect_ticks):
    n = int(fps)  # one second
    src = open_source(_frames(tmp_path / "f", n), fps=fps)
    used = list(ticks(src, 0.0, 1.0))
    tick_ids = [k for ks, *_ in used for k in ks]
    assert tick_ids == list(range(expect_ticks))
    for ks, i, t, img in used:  # each tick shows the frame nearest to it in time (the last: its interval)
        for k in ks:
            d = k / LOG_HZ - t
            assert abs(d) <= 0.5 / fps + 1e-9 or (i == n - 1 and 0 <= d < 1.0 / fps)
            assert img[0, 0, 0] == i * 7 % 255


def _cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "pacerplus", *args], capture_output=True, text=True, timeout=120)


def test_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video")
    empty = tmp_path / "empty"
    empty.mkdir()
    frames = _frames(tmp_path / "frames", 5)
    cases = [
        ((str(bad), "--out", str(tmp_path / "o1")), "not a readable video"),
        ((str(empty), "--out", str(tmp_path / "o2"), "--fps", "30"), "no frames in the folder"),
        ((str(frames), "--out", str(tmp_path / "o3")), "give --fps"),
        ((str(frames), "--out", str(tmp_path / "o4"), "--fps", "30", "--fov", "160"), "--fov 160"),
        ((str(frames), "--out", str(tmp_path / "o5"), "--fps", "30", "--start", "0.1", "--end", "0.05"), "--end 0.05 is not after"),
        ((str(frames), "--out", str(tmp_path / "o6"), "--fps", "30"), "no person found"),
    ]
    for args, msg in cases:
        res = _cli("import-video", *args)
        lines = res.stderr.strip().splitlines()
        assert res.returncode in (2, 3), (args, res.stderr)
        assert len(lines) == 1 and msg in lines[0] and "Traceback" not in res.stderr, (args, res.stderr)


@pytest.mark.slow
def test_import_rendered_walk_within_the_goal(tmp_path):
    """walk_flat at 640x360, 1.5 s: one person 12-15 m away; tracked every visible frame, one id, the
    log passes inspect --check, the ground position within 0.35 m (median) with the camera given."""
    from pacerplus.synth.presets import preset_scenarios
    from pacerplus.video.importer import ImportOptions, import_video
    from pacerplus.video.score import score_log
    from pacerplus.video.synthetic import render_video, still_camera

    sc = next(s for s in preset_scenarios("benchmark", 0) if s.name == "walk_flat")
    truth = render_video(still_camera(sc, 640, 360, duration=1.5), tmp_path / "walk.mp4")
    cam = truth.camera
    res = import_video(tmp_path / "walk.mp4", tmp_path / "log",
                       ImportOptions(fov=float(np.degrees(cam.hfov)), camera_height=cam.position[2],
                                     pitch=float(np.degrees(cam.pitch))), say=lambda _: None)
    assert res.frames == 45 and res.tracks == 1
    s = score_log(tmp_path / "log", res.segment, truth)
    assert s.visible == 45 and s.tracked == 45 and s.switches == 0
    assert np.median([e for _, e in s.errors]) < 0.35
    check = _cli("inspect", str(tmp_path / "log"), "--check")
    assert check.returncode == 0 and "lidar     none" in check.stdout, check.stdout + check.stderr


@pytest.mark.slow
@pytest.mark.parametrize("name, min_share", [("far_small", 0.9), ("half_out_of_frame", 0.25)])
def test_small_far_person_and_person_cut_by_the_border_are_tracked(tmp_path, name, min_share):
    """1 s at 1280x720: far_small's person is ~55 px tall at 40 m (found by the fine scan windows),
    half_out_of_frame's is cut by the right border (found by windows overhanging it): one track each."""
    from pacerplus.synth.presets import preset_scenarios
    from pacerplus.video.importer import ImportOptions, import_video
    from pacerplus.video.score import score_log
    from pacerplus.video.synthetic import render_video, still_camera

    sc = next(s for s in preset_scenarios("benchmark", 0) if s.name == name)
    truth = render_video(still_camera(sc, 1280, 720, duration=1.0), tmp_path / "v.mp4")
    cam = truth.camera
    res = import_video(tmp_path / "v.mp4", tmp_path / "log",
                       ImportOptions(fov=float(np.degrees(cam.hfov)), camera_height=cam.position[2],
                                     pitch=float(np.degrees(cam.pitch))), say=lambda _: None)
    s = score_log(tmp_path / "log", res.segment, truth)
    assert res.tracks == 1 and s.switches == 0
    assert s.visible == 30 and s.tracked >= min_share * s.visible, (s.tracked, s.visible)


@pytest.mark.slow
def test_a_child_fully_seen_is_placed_from_its_feet(tmp_path):
    """A 1.2 m child walking ~10 m away under a 2.1 m camera. Rendered as walk_flat's person (the mean
    skeleton, 1.65 m) under the FRONT camera raised 1.65 / 1.2 times: the same image as the whole
    scene scaled by k = 1.2 / 1.65 about the ground below the camera, so it is imported with the
    camera at 2.1 m and scored against the truth scaled by k. Its feet point lies 2.25x as far as
    its head point at 1.70 m, which alone would place it from the head (5.3 m off); seen whole, it is
    placed from the feet."""
    from dataclasses import replace

    from pacerplus.synth.presets import preset_scenarios
    from pacerplus.video.importer import ImportOptions, import_video
    from pacerplus.video.score import score_log
    from pacerplus.video.synthetic import render_video, still_camera

    k = 1.2 / 1.65
    sc = still_camera(next(s for s in preset_scenarios("benchmark", 0) if s.name == "walk_flat"), 640, 360, duration=1.5)
    front = next(c for c in sc.cameras if c.name == "FRONT")
    raised = replace(front, position=(front.position[0], front.position[1], front.position[2] / k))
    truth = render_video(replace(sc, cameras=(raised,)), tmp_path / "child.mp4")
    truth = replace(truth, centre=truth.centre * k, camera=front)
    res = import_video(tmp_path / "child.mp4", tmp_path / "log",
                       ImportOptions(fov=float(np.degrees(front.hfov)), camera_height=front.position[2],
                                     pitch=float(np.degrees(front.pitch))), say=lambda _: None)
    s = score_log(tmp_path / "log", res.segment, truth)
    assert res.tracks == 1 and s.tracked == s.visible == 45 and s.switches == 0
    ranges = [r for r, _ in s.errors]
    assert 8.0 < np.median(ranges) < 12.0
    assert np.median([e for _, e in s.errors]) < 0.35
