"""The scene video of `pacerplus animate`: every simulated pedestrian in one MuJoCo scene (kinematic
replay of their qpos), the terrain and the preset's props, seen by the spec's free camera or by the
log's camera (`pacerplus.animate.logcam`, over the log's image where there is one)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from pacerplus.animate.spec import Camera
from pacerplus.body.humanoid import QPOS_SIZE, add_humanoid, humanoid_index, new_scene_spec
from pacerplus.core.heightgrid import HeightGrid

if TYPE_CHECKING:
    from pacerplus.animate.logcam import LogCamera


def scene_spec(n_peds: int, terrain: HeightGrid | None, props: tuple, width: int, height: int) -> mujoco.MjSpec:
    """The scene (terrain, props, humanoids p0/ .. p{n-1}/) before compiling, framebuffer at least width x height."""
    spec = new_scene_spec(terrain)
    spec.visual.global_.offwidth = max(width, 64)
    spec.visual.global_.offheight = max(height, 64)
    spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
    spec.visual.headlight.diffuse = [0.7, 0.7, 0.7]
    if props:
        from pacerplus.synth.looks import add_materials
        from pacerplus.synth.props import add_props

        add_props(spec, props, add_materials(spec))
    for i in range(n_peds):
        add_humanoid(spec, f"p{i}/")
    return spec


def scene_model(n_peds: int, terrain: HeightGrid | None, props: tuple, camera: Camera) -> mujoco.MjModel:
    return scene_spec(n_peds, terrain, props, camera.width, camera.height).compile()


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


def video_times(starts: list[float], lengths: list[int], max_frames: int, fps: float = 30.0) -> np.ndarray:
    """[N] s: the 30 Hz times from the first pedestrian's start to the last one's end (at most max_frames)."""
    t0 = min(starts)
    t1 = max(s + (n - 1) / fps for s, n in zip(starts, lengths))
    return t0 + np.arange(min(int(round((t1 - t0) * fps)) + 1, max_frames)) / fps


def log_camera_frames(qpos: list[np.ndarray], starts: list[float], terrain: HeightGrid | None, props: tuple,
                      cam: "LogCamera", width: int, use_image: bool, max_frames: int) -> Iterator[np.ndarray]:
    """[h, w, 3] uint8 frames seen by the log's camera at the video times: pedestrian i (qpos[i] [T, 76] from
    time starts[i] s at 30 Hz) drawn while it exists; over the log's latest image at or before each time."""
    from pacerplus.animate.logcam import LogCameraRenderer, decode
    from pacerplus.motion.render import terrain_window

    times = video_times(starts, [len(q) for q in qpos], max_frames)
    poses = cam.poses_at(times)
    img_t, jpegs = cam.images() if (use_image and cam.images is not None) else (np.zeros(0), [])
    if terrain is not None:
        xy = np.concatenate([q[:, :2] for q in qpos] + [poses[:, :2, 3]])
        terrain = terrain_window(terrain, xy, 12.0, 160)
    r = LogCameraRenderer(cam, len(qpos), terrain, props, width)
    shown, image = -1, None
    try:
        for t, pose in zip(times, poses):
            if len(img_t):
                i = int(np.searchsorted(img_t, t + 1e-6, side="right")) - 1
                if i != shown:
                    shown, image = i, (decode(jpegs[i], (r.w, r.h)) if i >= 0 else None)
            frame = []
            for q, s in zip(qpos, starts):
                k = int(round((t - s) * 30.0))
                frame.append(q[k] if 0 <= k < len(q) else None)
            yield r.render(frame, pose, image, mask=False)[0]
    finally:
        r.close()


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
