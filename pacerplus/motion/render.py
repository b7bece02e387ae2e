"""Render MotionClips with MuJoCo's offscreen renderer: MP4 video or a PNG contact sheet; and the
side-by-side pieces (`BodyRenderer` of one qpos from the side, `label`, `encode_mp4`, `terrain_window`)
that the report's video and `pacerplus track` share."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import cv2
import mujoco
import numpy as np

from pacerplus.core.artefacts import write_bytes, write_png
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import build_humanoid, build_humanoid_spec, set_state_from_frame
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


# -- side by side (the report's video, `pacerplus track`) ----------------------------------------

def terrain_window(terrain: HeightGrid, xy: np.ndarray, margin: float, max_cells: int) -> HeightGrid:
    """The part of `terrain` within `margin` of the path `xy [T, 2]`, decimated to at most
    `max_cells` per side (rendering a fine hfield with osmesa is slow; looks do not need it)."""
    xs, ys = terrain.cell_centres()
    lo, hi = np.min(xy, axis=0) - margin, np.max(xy, axis=0) + margin
    ix = np.flatnonzero((xs >= lo[0]) & (xs <= hi[0]))
    iy = np.flatnonzero((ys >= lo[1]) & (ys <= hi[1]))
    if len(ix) < 2 or len(iy) < 2:
        return terrain
    step = max(1, int(np.ceil(max(len(ix), len(iy)) / max_cells)))
    ix, iy = ix[::step], iy[::step]
    if len(ix) < 2 or len(iy) < 2:
        return terrain
    cell = terrain.cell * step
    heights = terrain.heights[np.ix_(iy, ix)]
    origin = (float(xs[ix[0]] - cell / 2), float(ys[iy[0]] - cell / 2))
    return HeightGrid(origin=origin, cell=cell, heights=heights)


class BodyRenderer:
    """Renders the humanoid at a given qpos on the terrain, camera following the pelvis."""

    def __init__(self, terrain: HeightGrid | None, width: int, height: int, distance: float) -> None:
        spec = build_humanoid_spec(terrain)
        spec.visual.global_.offwidth = max(width, 64)
        spec.visual.global_.offheight = max(height, 64)
        spec.visual.headlight.ambient = [0.45, 0.45, 0.45]
        spec.visual.headlight.diffuse = [0.7, 0.7, 0.7]
        spec.visual.rgba.haze = [0.75, 0.82, 0.9, 1.0]
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, height=height, width=width)
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.distance = distance
        self.camera.elevation = -12.0
        self.camera.azimuth = 90.0  # looking along +y: the side view of a walk along x

    def render(self, qpos: np.ndarray) -> np.ndarray:
        """[H, W, 3] uint8 of the body at `qpos [76]`."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        self.camera.lookat[:] = [qpos[0], qpos[1], qpos[2] - 0.1]
        self.renderer.update_scene(self.data, camera=self.camera)
        return self.renderer.render().copy()

    def close(self) -> None:
        self.renderer.close()


def label(image: np.ndarray, text: str) -> np.ndarray:
    out = np.ascontiguousarray(image.copy())
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, text, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def encode_mp4(path: Path, frames: Iterable[np.ndarray], fps: float = 30.0) -> Path:
    """H.264 MP4 (yuv420p, one encoder thread, no timestamps in metadata) written atomically."""
    import imageio.v2 as imageio

    with tempfile.TemporaryDirectory(dir=path.parent) as tmp:
        out = Path(tmp) / f"video{path.suffix}"
        writer = imageio.get_writer(
            out,
            fps=fps,
            codec="libx264",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            ffmpeg_params=["-threads", "1", "-crf", "26", "-preset", "fast", "-map_metadata", "-1",
                           "-fflags", "+bitexact", "-flags:v", "+bitexact", "-movflags", "+faststart"],
            pixelformat="yuv420p",
        )
        for f in frames:
            writer.append_data(f)
        writer.close()
        return write_bytes(path, out.read_bytes())
