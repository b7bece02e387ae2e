"""`pacerplus animate` seen by the log's camera: on a run of the tiny synthetic log (ingested, the log's
ground truth as the pose3d reference) and on the tiny preset. The rendered body must land on the log's
own 2D box of the pedestrian, so a wrong pose, axis, focal length or principal point fails."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from pacerplus.animate.logcam import LogCameraRenderer, decode, preset_camera, run_camera
from pacerplus.animate.runner import SUMMARY, VIDEO
from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.core.artefacts import read_npz, read_parquet
from pacerplus.core.catalogue import BOXES2D, REFERENCE, ground_truth_clip_path
from pacerplus.core.config import load_config
from pacerplus.core.stage import StageContext
from pacerplus.motion.clip import MotionClip
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.registry import run_stage
from pacerplus.synth.generate import T0_MICROS, generate_preset
from pacerplus.synth.motion import pedestrian_clip
from pacerplus.synth.presets import preset_scenarios
from pacerplus.synth.terrain import terrain_height

SEG = "synth_tiny_tiny_seed0"
TINY = "simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n"
WIDTH = 240  # px of the video (the log's 320 x 214 scaled: 240 x 160)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(log, run): the tiny preset's log, ingested; ped_0's ground truth written as its pose3d reference."""
    log, run = tmp_path_factory.mktemp("log"), tmp_path_factory.mktemp("run")
    generate_preset("tiny", 0, log)
    run_stage(StageContext("ingest", load_config(None), log, run, SEG))
    REFERENCE.path(run / SEG, "ped_0").parent.mkdir(parents=True)
    MotionClip.load(ground_truth_clip_path(log, SEG, "ped_0")).save(REFERENCE.path(run / SEG, "ped_0"))
    return log, run


def _boxes(run: Path, camera: str, scale: float) -> list[tuple[float, np.ndarray]]:
    """(t, [u0, v0, u1, v1] in video px) of ped_0's 2D boxes of the log in `camera`."""
    rows = [r for r in read_parquet(BOXES2D.path(run / SEG)).to_pylist() if r["camera"] == camera and r["laser_object_id"] == "ped_0"]
    assert rows
    return [(r["t"], scale * np.array([r["center_u"] - r["width_px"] / 2, r["center_v"] - r["height_px"] / 2,
                                       r["center_u"] + r["width_px"] / 2, r["center_v"] + r["height_px"] / 2])) for r in rows]


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    area = lambda x: (x[2] - x[0]) * (x[3] - x[1])  # noqa: E731
    return w * h / (area(a) + area(b) - w * h)


def _body_box(mask: np.ndarray) -> np.ndarray:
    ys, xs = np.nonzero(mask)
    assert len(xs), "no body pixel in the frame"
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)


def test_simulated_pedestrian_lands_in_its_log_box(tiny_run: tuple[Path, Path], tmp_path: Path) -> None:
    log, run = tiny_run
    (tmp_path / "tiny.yaml").write_text(TINY)
    spec = tmp_path / "cam.yaml"
    spec.write_text(f"scene: {{run: {{dir: {run}, log: {log}}}}}\ncamera: {{log: FRONT, width: {WIDTH}}}\n"
                    "pedestrians:\n  - from: ped_0\n    content: [{motion: wave_right, start: 0.3, duration: 1.0}]\n")
    out = tmp_path / "out"
    assert main(["animate", str(spec), "--out", str(out), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml")]) == 0
    summary = json.loads((out / SUMMARY).read_text())
    assert summary["camera"] == {"kind": "log", "name": "FRONT", "log_image_size": [320, 214], "over_log_images": True}
    sim, _ = read_npz(out / "ped_0" / "sim.npz")
    cam = run_camera(run / SEG, log, SEG, "FRONT", "test")
    img_t, jpegs = cam.images()
    r = LogCameraRenderer(cam, 1, None, (), WIDTH)
    video = imageio.get_reader(out / VIDEO)
    try:
        assert (r.w, r.h) == (240, 160) and video.get_data(0).shape == (160, 240, 3)
        for t, box in _boxes(run, "FRONT", WIDTH / cam.width)[::4]:
            k = int(round((t - sim["t"][0]) * 30))
            pose = cam.poses_at([t])[0]
            u, v = cam.project(sim["qpos"][k : k + 1, :3], pose, WIDTH)[0]
            assert box[0] <= u <= box[2] and box[1] <= v <= box[3], (t, (u, v), box)  # the pelvis in its box
            image = decode(jpegs[int(np.searchsorted(img_t, t + 1e-6, side="right")) - 1], (r.w, r.h))
            rgb, body = r.render([sim["qpos"][k]], pose, image)
            assert _iou(_body_box(body), box) > 0.6, (t, _body_box(body), box)  # the rendered body on its box
            # the video frame is the log's picture away from the body (H.264 noise aside)
            frame = video.get_data(k).astype(int)
            assert np.abs(frame - image.astype(int))[~body].mean() < 6
            assert np.array_equal(rgb[~body], image[~body])
    finally:
        video.close()
        r.close()


def test_preset_camera_sees_the_preset_pedestrian_on_its_box(tiny_run: tuple[Path, Path]) -> None:
    """The tiny preset's FRONT camera and ego drive (scene time 0 = the log's first frame): its
    ground-truth pedestrian rendered there lands on the generated log's 2D boxes."""
    _, run = tiny_run
    (sc,) = preset_scenarios("tiny", 0)
    clip = pedestrian_clip(sc.pedestrians[0], sc.duration, 0.0, lambda x, y: terrain_height(sc.terrain, x, y))
    cam = preset_camera(sc, "FRONT", "test")
    r = LogCameraRenderer(cam, 1, None, (), WIDTH)
    try:
        boxes = _boxes(run, "FRONT", WIDTH / cam.width)
        for t_log, box in boxes[:: max(1, len(boxes) // 4)]:
            t = t_log - T0_MICROS / 1e6
            k = int(round(t * 30))
            _, body = r.render([qpos_from_frame(clip.root_pos[k], clip.local_quat[k])], cam.poses_at([t])[0])
            assert _iou(_body_box(body), box) > 0.7, (t, _body_box(body), box)
    finally:
        r.close()


@pytest.mark.parametrize("camera, scene, needle", [
    ("{log: FRONT}", "{flat: true}", "the flat scene has no log camera"),
    ("{log: REAR}", "{preset: {name: tiny}}", "has no camera 'REAR'; cameras: FRONT, FRONT_LEFT"),
    ("{log: FRONT, azimuth: 30}", "{preset: {name: tiny}}", "azimuth: only for the free camera"),
    ("{image: false}", "{flat: true}", "'image' needs 'log'"),
])
def test_log_camera_refusals(camera: str, scene: str, needle: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text(f"scene: {scene}\ncamera: {camera}\npedestrians:\n  - path: [[0, 0], [2, 0]]\n    duration: 1\n")
    assert main(["animate", str(spec), "--out", str(tmp_path / "out")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "out").exists()


def test_camera_option_overrides_the_spec(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text("scene: {flat: true}\ncamera: {azimuth: 30}\npedestrians:\n  - path: [[0, 0], [2, 0]]\n    duration: 1\n")
    assert main(["animate", str(spec), "--out", str(tmp_path / "out"), "--camera", "log:FRONT"]) == 3
    assert "the flat scene has no log camera" in capsys.readouterr().err
    assert main(["animate", str(spec), "--out", str(tmp_path / "out"), "--camera", "side"]) == 2
    assert "expected free or log:NAME" in capsys.readouterr().err


@pytest.mark.parametrize("intrinsic", [(300.0, 300.0, 160.0, 107.0), (280.0, 300.0, 215.0, 70.0)])
def test_off_centre_and_non_square_intrinsics(intrinsic: tuple[float, ...]) -> None:
    """A camera whose principal point is off the image centre (and f_u != f_v): each body's projected joints
    fall where its pixels are drawn (a missing crop shift or stretch moves the pixels by tens of px)."""
    from pacerplus.animate.logcam import LogCamera
    from pacerplus.body.skeleton import SKELETON
    from pacerplus.motion.procedural import PedestrianSpec, generate

    vfc = np.eye(4)
    vfc[:3, 3] = (1.5, 0.0, 1.6)
    cam = LogCamera("TEST", np.array(intrinsic), vfc, 320, 214, np.array([0.0, 1.0]), np.tile(np.eye(4), (2, 1, 1)))
    peds = [generate(PedestrianSpec(path=[(x, y), (x + 0.1, y)], speed=0.0, duration=0.2, seed=0)) for x, y in ((9.0, 2.5), (12.0, -3.0))]
    r = LogCameraRenderer(cam, 2, None, (), 320)
    try:
        for i in range(2):
            q = [qpos_from_frame(p.root_pos[0], p.local_quat[0]) if j == i else None for j, p in enumerate(peds)]
            _, body = r.render(q, np.eye(4))
            joints = cam.project(peds[i].joint_positions()[0], np.eye(4), 320)
            u0, v0, u1, v1 = _body_box(body)
            assert abs(joints[:, 0].mean() - (u0 + u1) / 2) < 3 and abs(joints[SKELETON.index("Pelvis"), 1] - (v0 + v1) / 2) < 8
            assert u0 - 2 <= joints[:, 0].min() and joints[:, 0].max() <= u1 + 2
            assert v0 - 2 <= joints[:, 1].min() and joints[:, 1].max() <= v1 + 2
    finally:
        r.close()
