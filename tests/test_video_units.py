"""pacerplus.video pieces without a video: anchors / decoding, camera geometry and its estimate, tracker."""

from __future__ import annotations

import numpy as np
import pytest

from pacerplus.core.errors import UsageError
from pacerplus.video import anchors as anc
from pacerplus.video.camera import Camera, estimate_mount, intrinsics
from pacerplus.video.tracker import Tracker, TrackerSettings


def test_anchors_count_order_and_decoding():
    a = anc.ssd_anchors()
    assert a.shape == (2254, 2)
    assert np.allclose(a[0], [0.5 / 28, 0.5 / 28]) and np.allclose(a[1], a[0])  # two anchors per 28x28 cell
    assert np.allclose(a[1568], [0.5 / 14, 0.5 / 14])  # then the 14x14 layer
    assert np.allclose(a[-1], [6.5 / 7, 6.5 / 7])  # three stride-32 layers share the 7x7 cells
    raw = np.zeros((2254, 12))
    raw[100, 4:8] = [11.2, -22.4, 11.2, -22.4 - 44.8]  # hips 11.2 px right / 22.4 px up of the anchor
    scores = np.full(2254, -200.0)
    scores[100] = 3.0
    boxes, kp, s = anc.decode(raw, scores, a)
    circle = anc.body_circles(kp[100:101])[0]
    assert np.allclose(circle, [a[100, 0] + 0.05, a[100, 1] - 0.1, 0.2])
    assert s[100] == pytest.approx(1 / (1 + np.exp(-3.0))) and s[0] == pytest.approx(1 / (1 + np.exp(100.0)))


def test_nms_keeps_the_best_of_overlapping_boxes():
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [50, 50, 60, 60]], float)
    assert anc.nms(boxes, np.array([0.5, 0.9, 0.7]), 0.35).tolist() == [1, 2]


def test_intrinsics_and_refusals():
    fx, fy, cx, cy = intrinsics(1280, 720, 90.0, None)
    assert fx == pytest.approx(640.0) and (cx, cy) == (640.0, 360.0)
    assert intrinsics(640, 480, None, "500,510,320,240") == (500.0, 510.0, 320.0, 240.0)
    for fov in (19.0, 151.0):
        with pytest.raises(UsageError, match="--fov"):
            intrinsics(640, 480, fov, None)
    with pytest.raises(UsageError, match="--intrinsics"):
        intrinsics(640, 480, None, "500,510")


def test_ground_back_projection_round_trip():
    cam = Camera(1000.0, 1000.0, 640.0, 360.0, 1280, 720, 2.1, np.radians(3.0))
    pts = np.array([[5.0, 1.0, 0.0], [20.0, -3.0, 0.0], [40.0, 4.0, 0.0]])
    uv = cam.project(pts)
    back, ok = cam.ground_points(uv[:, 0], uv[:, 1])
    assert ok.all() and np.allclose(back, pts, atol=1e-9)
    _, ok = cam.ground_points(np.array([640.0]), np.array([300.0]))  # above the horizon
    assert not ok.any()


def test_mount_estimate_recovers_height_and_pitch():
    true = Camera(900.0, 900.0, 640.0, 360.0, 1280, 720, 2.4, np.radians(4.0))
    rng = np.random.default_rng(0)
    feet = np.column_stack([rng.uniform(6, 30, 60), rng.uniform(-5, 5, 60), np.zeros(60)])
    foot_uv = true.project(feet)
    top = true.project(feet + [0, 0, 1.7])[:, 1] + rng.normal(0, 0.5, 60)
    top[:3] -= 40  # a few bad boxes (arms raised): the robust loss ignores them
    est = estimate_mount(Camera(900.0, 900.0, 640.0, 360.0, 1280, 720, 1.5, 0.0), foot_uv, top,
                         np.arange(60) // 6, person=1.7)
    assert est.height == pytest.approx(2.4, abs=0.05)
    assert np.degrees(est.pitch) == pytest.approx(4.0, abs=0.3)
    assert est.height_spread < 0.2


def _walk(x0: float, vx: float, frames: range, h: float = 100.0) -> dict[int, np.ndarray]:
    return {k: np.array([x0 + vx * k, 300.0, x0 + vx * k + 0.4 * h, 300.0 + h]) for k in frames}


def test_tracker_keeps_ids_through_a_gap_and_drops_short_tracks():
    fps = 30.0
    a = _walk(100.0, 4.0, range(0, 90))  # moves right
    b = _walk(900.0, -4.0, [k for k in range(0, 90) if not 30 <= k < 55])  # hidden for 25 frames, comes back
    blip = _walk(600.0, 0.0, range(10, 16))  # 6 frames: shorter than the minimum track
    tr = Tracker(TrackerSettings())
    for k in range(90):
        boxes = [d[k] for d in (a, b, blip) if k in d]
        tr.update(k, k / fps, np.array(boxes).reshape(-1, 4), np.ones(len(boxes), bool))
    tracks = tr.tracks(fps)
    assert len(tracks) == 2
    first = {t.uid: min(t.boxes) for t in tracks}
    assert first == {0: 0, 1: 0}
    right = next(t for t in tracks if t.boxes[0][0] < 500)
    left = next(t for t in tracks if t.boxes[0][0] > 500)
    assert len(right.boxes) == 90 and len(left.boxes) == 65  # the same id before and after the gap
    assert min(k for k in left.boxes if k >= 55) == 55


def test_scan_windows_reach_past_the_border_and_down_to_small_people():
    from pacerplus.video.detector import FINE_WINDOW, MIN_WINDOW, OVERHANG, ScanSchedule, scan_windows

    wins = scan_windows(1280, 720)
    sizes = sorted({s for _, _, s in wins})
    assert sizes[0] == MIN_WINDOW and sizes[-1] == 720
    for s in sizes[:-1]:  # below the short side: the outermost windows overhang every border
        level = [(x, y) for x, y, size in wins if size == s]
        pad = round(OVERHANG * s)
        assert min(x for x, _ in level) == -pad and max(x for x, _ in level) == 1280 - s + pad
        assert min(y for _, y in level) == -pad and max(y for _, y in level) == 720 - s + pad
    # a person cut by the right border (centre 20 px inside it) lies in the inner half of some window
    assert any(x + s / 4 <= 1260 <= x + 3 * s / 4 and s == MIN_WINDOW for x, _, s in wins)
    sch = ScanSchedule(1280, 720, every=15, fine_every=30)
    fine = [w for w in wins if w[2] < FINE_WINDOW]
    assert sch.windows(0) == [w for w in wins if w[2] >= FINE_WINDOW] + fine  # first frame: all
    got = [sch.windows(k) for k in range(1, 61)]
    assert sorted(w for g in got[29:59] for w in g if w[2] < FINE_WINDOW) == sorted(fine)  # once per period
    assert max(len(g) for g in got if len(g) < 20) <= -(-len(fine) // 30)  # spread evenly
    assert [k for k, g in enumerate(got, 1) if wins[0] in g] == [15, 30, 45, 60]  # coarse every 15 frames


def test_tracker_hysteresis_weak_detections_continue_but_never_start_a_track():
    fps = 30.0
    a = _walk(100.0, 4.0, range(0, 60))
    b = _walk(800.0, 0.0, range(0, 60))
    tr = Tracker(TrackerSettings(birth_score=0.5))
    for k in range(60):
        sa = 0.9 if k < 5 else 0.35  # sure at first, then weak
        tr.update(k, k / fps, np.array([a[k], b[k]]), np.ones(2, bool), np.array([sa, 0.4]))
    tracks = tr.tracks(fps)
    assert len(tracks) == 1 and len(tracks[0].boxes) == 60  # b (always weak) never starts one


def test_boxes_inside_a_nearer_person_are_dropped():
    from pacerplus.video.detector import _inside_nearer

    near = [250.0, 395.0, 395.0, 720.0]
    legs = [290.0, 500.0, 340.0, 640.0]  # inside the near person's box: their legs
    beside = [135.0, 380.0, 243.0, 537.0]  # a person beside them, farther away
    assert _inside_nearer(np.array([near, legs, beside])).tolist() == [False, True, False]


def test_tracker_refuses_a_jump_to_another_persons_legs():
    fps = 30.0
    tr = Tracker(TrackerSettings())
    far = _walk(400.0, -4.0, range(0, 30), h=160.0)  # bottom at 460
    for k in range(30):
        tr.update(k, k / fps, far[k][None], np.ones(1, bool))
    (t,) = tr.active
    merged = far[29] + [-8.0, 0.0, 0.0, 50.0]  # its box pulled down onto a nearer person's legs: IoU 0.7
    assert anc.iou(merged[None], t.predicted_box()[None])[0, 0] > 0.2
    tr.update(30, 30 / fps, merged[None], np.ones(1, bool))
    assert 30 not in t.boxes and len(tr.active) == 2  # not taken (a tentative track starts from it)


def test_convert_blazepose_replaces_only_its_own_notice_block(tmp_path):
    import importlib.util
    import shutil

    from pacerplus.core.paths import MODELS_DIR

    spec = importlib.util.spec_from_file_location("convert_blazepose", MODELS_DIR.parents[1] / "scripts" / "convert_blazepose.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    notice = tmp_path / "NOTICE"
    shutil.copyfile(MODELS_DIR / "NOTICE", notice)
    lines = notice.read_text().splitlines()
    own = lines[:mod.landmark_block_end(lines)]
    assert own[0] == mod.NOTICE_TITLE and any(line == "blazepose_full.onnx" for line in own)
    assert not any("policy" in line or "detector" in line for line in own)
    mod.write_notice(notice, own)  # the same block again: the file unchanged
    assert notice.read_bytes() == (MODELS_DIR / "NOTICE").read_bytes()
    mod.write_notice(notice, own[:-5] + ["blazepose_full.onnx", "  onnx sha256:   new", ""])
    text = notice.read_text()
    assert "  onnx sha256:   new" in text and text.count("blazepose_full.onnx\n") == 1
    assert text.endswith((MODELS_DIR / "NOTICE").read_text().split("policy/policy.onnx", 1)[1])  # the rest kept


def test_ground_point_from_the_head_when_the_box_bottom_is_cut():
    from pacerplus.video.boxes import NOMINAL_SIZE, ground_xy
    from pacerplus.video.detector import HEAD_TOP, SOLE

    cam = Camera(1377.0, 1377.0, 640.0, 360.0, 1280, 720, 2.1, np.radians(1.7))
    centre = np.array([14.0, -2.0])
    head = cam.project(np.array([[*centre, NOMINAL_SIZE[2]]]))[0]
    near = centre * (1 - NOMINAL_SIZE[0] / 2 / np.linalg.norm(centre))  # the nearest foot
    foot = cam.project(np.array([[*near, 0.0]]))[0]
    car_edge = cam.project(np.array([[*centre, 1.0]]))[0]  # legs hidden below 1 m
    face = head[1] + HEAD_TOP * (foot[1] - head[1]) / (1 + HEAD_TOP + SOLE)  # as BoxRefiner builds boxes
    whole = np.array([head[0] - 20, head[1], head[0] + 20, foot[1]])
    h_cut = car_edge[1] - face  # the landmark model's feet on the car's edge
    cut = np.array([head[0] - 20, face - HEAD_TOP * h_cut, head[0] + 20, car_edge[1] + SOLE * h_cut])
    xy, placed, by_head = ground_xy(np.stack([whole, cut]), np.array([True, False]), cam)
    assert placed.all() and by_head.tolist() == [False, True]
    assert np.linalg.norm(xy[0] - centre) < 0.05  # the whole person: from the feet
    assert np.linalg.norm(xy[1] - centre) < 0.5  # the cut one: from the head, not ~9 m too far
    feet_only, _ = cam.ground_points(np.array([cut[0] + 20]), np.array([cut[3]]))
    assert np.linalg.norm(feet_only[0, :2] - centre) > 5.0
    level = Camera(1377.0, 1377.0, 640.0, 360.0, 1280, 720, 1.75, 0.0)  # camera at head height
    assert not level.head_ground_points(np.array([640.0]), np.array([370.0]), 1.70)[1].any()


def test_a_whole_child_is_placed_from_the_feet_not_the_head():
    """A 1.2 m child fully seen under a 2.1 m camera: the feet point lies 2.25x as far as the head
    point at 1.70 m (a hidden-legs adult's ratio), but the feet were seen and the box is inside the
    image, so it is not cut: placed from the feet. The same box without feet seen, or at the image
    border, is cut: placed from the head."""
    from pacerplus.video.boxes import FEET_FAR_RATIO, NOMINAL_SIZE, cut_boxes, ground_xy

    cam = Camera(1377.0, 1377.0, 640.0, 360.0, 1280, 720, 2.1, np.radians(1.7))
    centre = np.array([10.0, 1.0])
    near = centre * (1 - NOMINAL_SIZE[0] / 2 / np.linalg.norm(centre))
    head = cam.project(np.array([[*centre, 1.2]]))[0]
    foot = cam.project(np.array([[*near, 0.0]]))[0]
    child = np.array([head[0] - 12, head[1], head[0] + 12, foot[1]])
    feet_pt = cam.ground_points(np.array([head[0]]), np.array([child[3]]))[0][0, :2]
    head_pt = cam.head_ground_points(np.array([head[0]]), np.array([child[1]]), NOMINAL_SIZE[2])[0][0, :2]
    assert np.linalg.norm(feet_pt) / np.linalg.norm(head_pt) > FEET_FAR_RATIO  # the ratio alone would fire
    boxes = np.stack([child] * 7)
    xy, placed, by_head = ground_xy(boxes, np.ones(7, bool), cam, window=7)
    assert placed.all() and not by_head.any()
    assert np.linalg.norm(xy - centre, axis=1).max() < 0.05
    _, _, by_head = ground_xy(boxes, np.zeros(7, bool), cam, window=7)  # no feet seen: cut
    assert by_head.all()
    # one frame of flickering feet evidence does not flip the running median
    flicker = np.ones(7, bool)
    flicker[3] = False
    assert not ground_xy(boxes, flicker, cam, window=7)[2].any()
    at_border = child + np.array([1280 - child[2] - 3, 0, 1280 - child[2] - 3, 0])  # right edge 3 px inside
    assert cut_boxes(np.stack([child, at_border]), np.ones(2, bool), cam).tolist() == [False, True]
