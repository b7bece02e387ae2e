"""Render MotionClips with MuJoCo's offscreen renderer: MP4 video or a PNG contact sheet."""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np

from pacerplus.core.artefacts import write_png
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import build_humanoid, set_state_from_frame
from pacerplus.motion.clip import MotionClip


class ClipRenderer:
    """Poses the humanoid frame by frame (kinematic, no physics) and renders a following camera."""

    def __init__(self, terrain: HeightGrid | None = None, width: int = 640, height: int = 480,
                 distance: float = 4.0, azimuth: float = 120.0, elevation: float = -15.0):
        self.model = build_humanoid(terrain=terrain)
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = distance
        self.camera.azimuth = azimuth
        self.camera.elevation = elevation

    def frame(self, clip: MotionClip, k: int) -> np.ndarray:
        set_state_from_frame(self.model, self.data, clip, k, with_velocity=False)
        self.camera.lookat[:] = clip.root_pos[k] + np.array([0.0, 0.0, -0.1])
        self.renderer.update_scene(self.data, self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def render_video(clip: MotionClip, path: str | Path, terrain: HeightGrid | None = None, width: int = 640,
                 height: int = 480, fps: float | None = None, **camera) -> Path:
    """Write an H.264 MP4 of the clip (at the clip's rate unless `fps`)."""
    import imageio.v2 as imageio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp{path.suffix}")  # ffmpeg needs the .mp4 suffix
    r = ClipRenderer(terrain, width, height, **camera)
    try:
        writer = imageio.get_writer(tmp, format="FFMPEG", fps=fps or clip.fps, codec="libx264",
                                    pixelformat="yuv420p", macro_block_size=8, ffmpeg_log_level="error")
        try:
            for k in range(clip.num_frames):
                writer.append_data(r.frame(clip, k))
        finally:
            writer.close()
        os.replace(tmp, path)
    finally:
        r.close()
        if tmp.exists():
            tmp.unlink()
    return path


def contact_sheet(clip: MotionClip, path: str | Path, terrain: HeightGrid | None = None, n: int = 8,
                  cols: int = 4, width: int = 320, height: int = 240, **camera) -> Path:
    """Write a PNG grid of `n` evenly spaced frames."""
    r = ClipRenderer(terrain, width, height, **camera)
    try:
        ks = np.linspace(0, clip.num_frames - 1, n).round().astype(int)
        tiles = [r.frame(clip, int(k)) for k in ks]
    finally:
        r.close()
    rows = int(np.ceil(n / cols))
    sheet = np.full((rows * height, cols * width, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        y, x = divmod(i, cols)
        sheet[y * height:(y + 1) * height, x * width:(x + 1) * width] = tile
    return write_png(path, sheet)
