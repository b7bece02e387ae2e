"""The tiny synthetic log end to end: counts seen by the reader, LiDAR geometry, boxes, determinism."""

from __future__ import annotations

import hashlib
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pacerplus.core.artefacts import read_json, read_npz
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds, list_segments
from pacerplus.io.waymo.summary import summarise_log
from pacerplus.synth import ego as ego_motion
from pacerplus.synth.generate import T0_MICROS, generate_preset
from pacerplus.synth.lidar import TopLidar
from pacerplus.synth.pedestrians import PosedClip, pose_pedestrian
from pacerplus.synth.presets import preset_scenarios
from pacerplus.synth.scene import OWNER_TERRAIN, build_scene
from pacerplus.synth.sensors import CAMERA_IDS, intrinsic, project, vehicle_from_camera
from pacerplus.synth.terrain import terrain_height

SEGMENT = "synth_tiny_tiny_seed0"


@pytest.fixture(scope="module")
def tiny_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("tiny")
    generate_preset("tiny", 0, out)
    return out


def test_reader_sees_expected_counts(tiny_log: Path) -> None:
    assert list_segments(tiny_log) == [SEGMENT]
    (summary,), problems = summarise_log(tiny_log)
    assert problems == {}
    reader = SegmentReader(tiny_log, SEGMENT)
    assert reader.num_rows("vehicle_pose") == 20
    assert reader.num_rows("camera_image") == 40  # 20 frames x FRONT, FRONT_LEFT
    assert reader.num_rows("lidar") == 20
    assert reader.num_rows("camera_calibration") == 2
    assert reader.num_rows("lidar_box") == 20  # one pedestrian, every frame
    assert reader.num_rows("lidar_hkp") == 20
    assert reader.num_rows("camera_box") >= 20
    assert reader.num_rows("camera_hkp") >= 20
    ts = reader.timestamps()
    assert ts[0] == T0_MICROS and np.all(np.diff(ts) == 100_000)
    assert summary["frames"] == 20 and len(summary["cameras"]) == 2
    assert summary["pedestrians"] == [{"id": "ped_0", "frames": 20, "lidar_keypoints": True, "camera_keypoints": True}]
    truth = tiny_log / "ground_truth" / SEGMENT
    clip = MotionClip.load(truth / "pedestrians" / "ped_0.npz")
    assert clip.fps == 30.0 and clip.num_frames == 58 and clip.t0 == pytest.approx(T0_MICROS * 1e-6)
    vis, meta = read_npz(truth / "visibility" / "ped_0.npz")
    assert vis["visible"].shape == (20, 2, 24) and vis["visible"].any()
    assert list(vis["camera_names"]) == ["FRONT", "FRONT_LEFT"] and meta["pedestrian_id"] == "ped_0"
    grid = HeightGrid.load(truth / "terrain.npz")
    assert grid.cell <= 0.02
    scene = read_json(truth / "scene.json")
    assert scene["pedestrian_ids"] == ["ped_0"] and len(scene["frame_timestamps_micros"]) == 20


def test_lidar_points_land_on_ray_hits_and_surfaces(tiny_log: Path) -> None:
    """The reader's range-image conversion puts the points back where the rays hit (< 5 um)."""
    (scenario,) = preset_scenarios("tiny", 0)
    reader = SegmentReader(tiny_log, SEGMENT)
    clouds = dict(iter_point_clouds(reader, world=True))
    scene = build_scene(scenario)
    lidar = TopLidar(scenario.lidar)
    clips = {p: MotionClip.load(tiny_log / "ground_truth" / SEGMENT / "pedestrians" / f"{p}.npz") for p in scene.ped_ids}
    for k in (0, 12):
        t = k / 10
        for i, pid in enumerate(scene.ped_ids):
            posed = PosedClip(clips[pid])
            pose_pedestrian(scene.data, scene.ped_mocap[i], posed, posed.frame_at(posed.clip.t0 + t))
        wfv = ego_motion.world_from_vehicle(scenario.ego, [t])[0]
        scene.set_ego_pose(wfv)
        mujoco.mj_forward(scene.model, scene.data)
        scan = lidar.scan(scene, wfv)
        hit = scan.geom >= 0
        points = clouds[T0_MICROS + k * 100_000][1]
        assert points.shape == (int(hit.sum()), 3) and len(points) > 10_000
        err = np.linalg.norm(points - scan.hits_world[hit], axis=1)
        assert err.max() < 5e-6  # measured 1.9 um (float32 ranges)
        on_terrain = scene.geom_owner[scan.geom[hit]] == OWNER_TERRAIN
        gz = terrain_height(scenario.terrain, points[on_terrain, 0], points[on_terrain, 1])
        # Points on terrain lie on its height function (kerb faces excluded: vertical there).
        flat = np.abs(points[on_terrain, 2] - gz) < 0.02
        assert flat.mean() > 0.97


def test_projected_3d_box_contains_2d_box(tiny_log: Path) -> None:
    (scenario,) = preset_scenarios("tiny", 0)
    reader = SegmentReader(tiny_log, SEGMENT)
    lb = reader.read("lidar_box").to_pylist()
    cb = reader.read("camera_box").to_pylist()
    cams = {CAMERA_IDS[c.name]: c for c in scenario.cameras}
    L, C = "[LiDARBoxComponent].box.", "[CameraBoxComponent].box."
    boxes3d = {(r["key.frame_timestamp_micros"], r["key.laser_object_id"]): r for r in lb}
    assert len(cb) > 0
    for r in cb:
        ts, cam = r["key.frame_timestamp_micros"], cams[r["key.camera_name"]]
        b = boxes3d[(ts, r["key.camera_object_id"].split("-")[0])]
        c = np.array([b[L + "center.x"], b[L + "center.y"], b[L + "center.z"]])
        size = np.array([b[L + "size.x"], b[L + "size.y"], b[L + "size.z"]])
        h = b[L + "heading"]
        axes = np.array([[np.cos(h), np.sin(h), 0], [-np.sin(h), np.cos(h), 0], [0, 0, 1]])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
        corners_v = c + (signs * size / 2) @ axes
        cam_from_vehicle = np.linalg.inv(vehicle_from_camera(cam))
        pc = corners_v @ cam_from_vehicle[:3, :3].T + cam_from_vehicle[:3, 3]
        uv, front = project(pc, intrinsic(cam, scenario.width, scenario.height))
        assert front.all()
        u0, v0 = r[C + "center.x"] - r[C + "size.x"] / 2, r[C + "center.y"] - r[C + "size.y"] / 2
        u1, v1 = r[C + "center.x"] + r[C + "size.x"] / 2, r[C + "center.y"] + r[C + "size.y"] / 2
        tol = 1.5  # px: rasterisation
        assert uv[:, 0].min() <= u0 + tol and uv[:, 0].max() >= u1 - tol
        assert uv[:, 1].min() <= v0 + tol and uv[:, 1].max() >= v1 - tol


def _digests(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_preset_and_seed_are_byte_identical(tiny_log: Path, tmp_path: Path) -> None:
    generate_preset("tiny", 0, tmp_path / "again")
    first, second = _digests(tiny_log), _digests(tmp_path / "again")
    assert len(first) >= 14 and first == second


def test_cli_writes_another_seed_and_rejects_unknown_presets(tiny_log: Path, tmp_path: Path,
                                                               capsys: pytest.CaptureFixture[str]) -> None:
    from pacerplus.pipeline.cli import main

    out = tmp_path / "seed1"
    assert main(["synth", "--preset", "tiny", "--seed", "1", "--out", str(out), "--width", "160", "--height", "108"]) == 0
    assert "rendering synth_tiny_tiny_seed1: frame 20/20" in capsys.readouterr().err
    reader = SegmentReader(out, "synth_tiny_tiny_seed1")
    assert reader.num_rows("camera_image") == 40
    a = MotionClip.load(tiny_log / "ground_truth" / SEGMENT / "pedestrians" / "ped_0.npz")
    b = MotionClip.load(out / "ground_truth" / "synth_tiny_tiny_seed1" / "pedestrians" / "ped_0.npz")
    assert not np.allclose(a.root_pos[:, 0], b.root_pos[:, 0])  # the seed moves the path
    assert main(["synth", "--preset", "huge", "--out", str(tmp_path / "x")]) == 2
    assert "--preset 'huge': expected one of tiny, demo, benchmark" in capsys.readouterr().err
