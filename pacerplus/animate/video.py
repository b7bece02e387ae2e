"""The scene video of `pacerplus animate`: every simulated pedestrian in one MuJoCo scene (kinematic
replay of their qpos), the terrain and the preset's props, seen by the spec's free camera."""

from __future__ import annotations

from collections.abc import Iterator

import mujoco
import numpy as np

from pacerplus.animate.spec import Camera
from pacerplus.body.humanoid import QPOS_SIZE, add_humanoid, humanoid_index, new_scene_spec
from pacerplus.core.heightgrid import HeightGrid


def scene_model(n_peds: int, terrain: HeightGrid | None, props: tuple, camera: Camera) -> mujoco.MjModel:
    spec = new_scene_spec(terrain)
    spec.visual.global_.offwidth = max(camera.width, 64)
    spec.visual.global_.offheight = max(camera.height, 64)
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.7, 0.7, 0.7]
    if props:
        from pacerplus.synth.looks import add_materials
        from pacerplus.synth.props import add_props

        add_props(spec, props, add_materials(spec))
    for i in range(n_peds):
        add_humanoid(spec, f"p{i}/")
    return spec.compile()


def scene_frames(qpos: list[np.ndarray], terrain: HeightGrid | None, props: tuple, camera: Camera,
                 max_frames: int) -> Iterator[np.ndarray]:
    """[H, W, 3] uint8 frames: pedestrian i at qpos[i][k] (a shorter one holds its last frame)."""
    from pacerplus.motion.render import terrain_window

    n = min(max(len(q) for q in qpos), max_frames)
    if terrain is not None:
        terrain = terrain_window(terrain, np.concatenate([q[:, :2] for q in qpos]), 6.0, 120)
    model = scene_model(len(qpos), terrain, props, camera)
    data = mujoco.MjData(model)
    slices = [humanoid_index(model, f"p{i}/").qpos_slice for i in range(len(qpos))]
    renderer = mujoco.Renderer(model, height=camera.height, width=camera.width)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = camera.distance, camera.azimuth, camera.elevation
    try:
        for k in range(n):
            frame = [np.asarray(q[min(k, len(q) - 1)], float) for q in qpos]
            for sl, q in zip(slices, frame):
                data.qpos[sl] = q[:QPOS_SIZE]
            mujoco.mj_kinematics(model, data)
            centre = np.mean([q[:3] for q in frame], axis=0) - np.array([0.0, 0.0, 0.1])
            cam.lookat[:] = camera.lookat if camera.lookat is not None else centre
            renderer.update_scene(data, camera=cam)
            yield renderer.render().copy()
    finally:
        renderer.close()


def side_by_side(left: np.ndarray, right: np.ndarray, labels: tuple[str, str], terrain: HeightGrid | None,
                 width: int, height: int, distance: float, max_frames: int) -> Iterator[np.ndarray]:
    """Frames of two simulations of one pedestrian (qpos [T, 76] each), side by side, camera following each."""
    from pacerplus.motion.render import BodyRenderer, label, terrain_window

    n = min(len(left), len(right), max_frames)
    if terrain is not None:
        terrain = terrain_window(terrain, np.concatenate([left[:n, :2], right[:n, :2]]), 4.0, 80)
    body = BodyRenderer(terrain, width, height, distance)
    try:
        for k in range(n):
            yield np.concatenate([label(body.render(np.asarray(left[k], float)), labels[0]),
                                  label(body.render(np.asarray(right[k], float)), labels[1])], axis=1)
    finally:
        body.close()
