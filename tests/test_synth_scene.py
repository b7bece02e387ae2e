"""Scene pieces: terrain heights match the ray-cast geometry, cameras follow Waymo's projection."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pacerplus.core.errors import InputError
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, standing_root_height
from pacerplus.synth import ego as ego_motion
from pacerplus.synth.labels import pedestrian_box
from pacerplus.synth.layout import street_terrain
from pacerplus.synth.motion import pedestrian_clip
from pacerplus.synth.pedestrians import PosedClip, pose_pedestrian
from pacerplus.synth.render import CameraRenderer
from pacerplus.synth.scene import build_scene
from pacerplus.synth.sensors import intrinsic, project, vehicle_from_camera, waymo_camera
from pacerplus.synth.spec import EgoSpec, LidarSpec, PedestrianSpec, Scenario, TerrainPiece
from pacerplus.synth.terrain import height_grid, terrain_height


def _scenario(peds=()) -> Scenario:
    terrain = street_terrain((-2.0, 30.0), crossing_x=10.0, bump_x=16.0, slope=(20.0, 5.0, 0.5))
    return Scenario(name="t", duration=1.0, terrain=terrain, props=(), pedestrians=tuple(peds),
                    ego=EgoSpec(speeds=((0.0, 0.0),)), cameras=(waymo_camera("FRONT"),), lidar=LidarSpec(columns=64),
                    width=160, height=120)


def test_terrain_height_matches_ray_cast_geometry() -> None:
    sc = _scenario()
    scene = build_scene(sc)
    mujoco.mj_forward(scene.model, scene.data)
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-1.0, 29.0, 400), rng.uniform(-9.0, 9.0, 400)])
    hits = []
    for x, y in xy:
        gid = np.array([-1], dtype=np.int32)
        d = mujoco.mj_ray(scene.model, scene.data, np.array([x, y, 5.0]), np.array([0.0, 0.0, -1.0]),
                          np.array([1, 0, 0, 0, 0, 0], np.uint8), 1, -1, gid)
        hits.append(5.0 - d)
    expected = terrain_height(sc.terrain, xy[:, 0], xy[:, 1])
    assert np.abs(np.array(hits) - expected).max() < 1e-6
    assert expected.max() > 0.6 and (expected > 0.1).mean() > 0.3  # the slope and sidewalks are there
    grid = height_grid(sc.terrain, (0.0, 28.0, -8.0, 8.0), 0.02)
    assert grid.cell == 0.02 and grid.shape == (800, 1400)
    centres_x, centres_y = grid.cell_centres()
    np.testing.assert_allclose(grid.heights[::97, ::89],
                               terrain_height(sc.terrain, *np.meshgrid(centres_x[::89], centres_y[::97])))


def test_bad_terrain_profile_is_an_input_error() -> None:
    bad = TerrainPiece("bad", (0.0, 1.0), (0.0, 1.0), ((0.5, 0.1), (0.2, 0.3)))
    with pytest.raises(InputError, match="bad"):
        terrain_height((bad,), np.zeros(1), np.zeros(1))


def test_rendered_sphere_lands_on_the_waymo_projection() -> None:
    """A pedestrian's head, rendered, sits where u = c_u - f y / x, v = c_v - f z / x puts it."""
    sc = _scenario([PedestrianSpec("p", ((8.0, 0.5), (9.0, 0.5)), speed=0.0, style="stand")])
    scene = build_scene(sc)
    lq = a_pose_local_quat()
    clip = MotionClip(np.array([[8.0, -1.0, standing_root_height(lq)]]), lq[None])
    posed = PosedClip(clip)
    pose_pedestrian(scene.data, scene.ped_mocap[0], posed, 0)
    wfv = ego_motion.world_from_vehicle(sc.ego, [0.0])[0]
    scene.set_ego_pose(wfv)
    mujoco.mj_forward(scene.model, scene.data)
    renderer = CameraRenderer(scene, sc.width, sc.height)
    _, seg = renderer.render("FRONT")
    renderer.close()
    head = SKELETON.index("Head")
    head_geom = [g for g in scene.ped_geoms(0) if scene.geom_joint[g] == head]
    rows, cols = np.nonzero(np.isin(seg, head_geom))
    cam = sc.cameras[0]
    cam_from_world = np.linalg.inv(wfv @ vehicle_from_camera(cam))
    p = cam_from_world[:3, :3] @ posed.positions[0, head] + cam_from_world[:3, 3]
    (uv,), _ = project(p[None], intrinsic(cam, sc.width, sc.height))
    assert len(rows) > 5
    assert abs((cols.mean() + 0.5) - uv[0]) < 1.0 and abs((rows.mean() + 0.5) - uv[1]) < 1.5


def test_pedestrian_box_encloses_every_shape_surface() -> None:
    spec = PedestrianSpec("p", ((0.0, 0.0), (3.0, 2.0)), gestures=(("wave", 0.0, 1.0),))
    clip = pedestrian_clip(spec, 1.0, 0.0, lambda x, y: np.zeros_like(x))
    sc = _scenario([spec])
    scene = build_scene(sc)
    posed = PosedClip(clip)
    pose_pedestrian(scene.data, scene.ped_mocap[0], posed, 15)
    mujoco.mj_forward(scene.model, scene.data)
    box = pedestrian_box(scene.model, scene.data, scene.ped_geoms(0), posed.rotations[15, 0])
    assert 1.6 < box.size[2] < 2.2 and 0.3 < box.size[1] < 1.2
    c, s = np.cos(box.heading), np.sin(box.heading)
    axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    # Rays from far outside towards the box centre hit the pedestrian only inside the box.
    rng = np.random.default_rng(1)
    dirs = rng.normal(size=(300, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    inside = 0
    for d in dirs:
        start = box.centre - 4.0 * d
        gid = np.array([-1], dtype=np.int32)
        dist = mujoco.mj_ray(scene.model, scene.data, start, d, np.array([0, 0, 1, 0, 0, 0], np.uint8), 1, -1, gid)
        if gid[0] >= 0:
            local = ((start + dist * d) - box.centre) @ axes.T
            assert np.all(np.abs(local) <= box.size / 2 + 1e-6)
            inside += 1
    assert inside > 100


def test_ego_speed_profile_integrates_to_distance() -> None:
    ego = EgoSpec(x0=2.0, speeds=((0.0, 4.0), (2.0, 0.0)))
    poses = ego_motion.world_from_vehicle(ego, np.array([0.0, 1.0, 2.0, 3.0]))
    np.testing.assert_allclose(poses[:, 0, 3], [2.0, 5.0, 6.0, 6.0], atol=1e-3)
    with pytest.raises(InputError):
        ego_motion.speed_at(EgoSpec(speeds=((0.0, 20.0),)), np.zeros(1))


def test_benchmark_preset_spans_motions_occlusions_and_terrains() -> None:
    from pacerplus.synth.presets import preset_scenarios

    scenarios = preset_scenarios("benchmark", 0)
    assert len(scenarios) >= 12 and len({s.name for s in scenarios}) == len(scenarios)
    assert {s.terrain_kind for s in scenarios} == {"flat", "curb", "slope"}
    assert {"legs_behind_car", "out_of_frame", "behind_pedestrian", "far"} <= {s.occlusion for s in scenarios}
    peds = [p for s in scenarios for p in s.pedestrians]
    assert {"walk", "run", "stand"} <= {p.style for p in peds}
    assert {"wave", "phone"} <= {g[0] for p in peds for g in p.gestures}
    assert any(p.stops for p in peds) and any(len(p.path) > 2 for p in peds)  # stop-and-go, a turn
    assert preset_scenarios("benchmark", 1)[0].pedestrians[0].path != scenarios[0].pedestrians[0].path


def test_unknown_prop_kind_is_an_input_error() -> None:
    from dataclasses import replace

    from pacerplus.synth.spec import Prop

    with pytest.raises(InputError, match="unknown kind 'spaceship'"):
        build_scene(replace(_scenario(), props=(Prop("spaceship", 0.0, 0.0),)))


def test_window_segmentation_matches_the_full_image() -> None:
    """The pedestrians' pixels from a window render (sub-frustum) equal those of the full render, and
    the window from their 3D boxes holds every one of them."""
    from pacerplus.synth.labels import pixel_window

    peds = [PedestrianSpec("a", ((9.0, 0.8), (11.0, -1.5)), speed=1.4), PedestrianSpec("b", ((14.0, -2.5), (12.0, 1.0)))]
    sc = replace_size(_scenario(peds), 240, 160)
    scene = build_scene(sc)
    posed = [PosedClip(pedestrian_clip(p, 1.0, 0.0, lambda x, y: terrain_height(sc.terrain, x, y))) for p in peds]
    wfv = ego_motion.world_from_vehicle(sc.ego, [0.0])[0]
    cam = sc.cameras[0]
    renderer = CameraRenderer(scene, sc.width, sc.height)
    keep = scene.geom_owner >= 0
    try:
        for frame in (0, 15, 30):
            for i, p in enumerate(posed):
                pose_pedestrian(scene.data, scene.ped_mocap[i], p, frame)
            scene.set_ego_pose(wfv)
            mujoco.mj_forward(scene.model, scene.data)
            boxes = [pedestrian_box(scene.model, scene.data, scene.ped_geoms(i), p.rotations[frame, 0]).corners()
                     for i, p in enumerate(posed)]
            window = pixel_window(boxes, wfv, vehicle_from_camera(cam), intrinsic(cam, sc.width, sc.height),
                                  sc.width, sc.height)
            _, dense = renderer.render(cam.name)
            full = renderer.segment_pixels(keep)
            part = renderer.segment_pixels(keep, window)
            np.testing.assert_array_equal(full.dense(), np.where(keep[np.maximum(dense, 0)] & (dense >= 0), dense, -1))
            r0, r1, c0, c1 = window
            assert (r1 - r0) * (c1 - c0) < 0.6 * sc.width * sc.height  # a real window, not the whole image
            assert len(full.rows) > 50
            np.testing.assert_array_equal(part.dense(), full.dense())
    finally:
        renderer.close()


def test_reused_rgb_matches_a_full_render_while_the_ego_stands() -> None:
    """Re-rendering only the windows where pedestrians are or were leaves no trace of their old places."""
    from pacerplus.synth.labels import pixel_window

    peds = [PedestrianSpec("a", ((9.0, 0.8), (11.0, -1.5)), speed=1.4), PedestrianSpec("b", ((14.0, -2.5), (12.0, 1.0)))]
    sc = replace_size(_scenario(peds), 240, 160)
    scene = build_scene(sc)
    posed = [PosedClip(pedestrian_clip(p, 1.0, 0.0, lambda x, y: terrain_height(sc.terrain, x, y))) for p in peds]
    wfv = ego_motion.world_from_vehicle(sc.ego, [0.0])[0]
    cam = sc.cameras[0]
    extr, intr = vehicle_from_camera(cam), intrinsic(cam, sc.width, sc.height)
    reusing, fresh = CameraRenderer(scene, sc.width, sc.height), CameraRenderer(scene, sc.width, sc.height)
    last = None
    try:
        for frame in range(0, 31, 5):  # the pedestrians move ~0.2 m between images
            for i, p in enumerate(posed):
                pose_pedestrian(scene.data, scene.ped_mocap[i], p, frame)
            scene.set_ego_pose(wfv)
            mujoco.mj_forward(scene.model, scene.data)
            boxes = [pedestrian_box(scene.model, scene.data, scene.ped_geoms(i), p.rotations[frame, 0]).corners()
                     for i, p in enumerate(posed)]
            windows = [pixel_window([b, prev], wfv, extr, intr, sc.width, sc.height) for b, prev in zip(boxes, last or boxes)]
            last = boxes
            img = reusing.render_rgb_reusing(cam.name, wfv.tobytes(), [w for w in windows if w is not None])
            ref = fresh.render_rgb(cam.name)
            diff = np.abs(img.astype(int) - ref.astype(int)).max(axis=-1)
            assert (diff > 2).mean() < 1e-3, (frame, int((diff > 2).sum()))
        assert frame == 30 and (ref != fresh.render_rgb(cam.name)).sum() == 0
    finally:
        reusing.close()
        fresh.close()


def replace_size(sc: Scenario, width: int, height: int) -> Scenario:
    from dataclasses import replace

    return replace(sc, width=width, height=height)
