"""The side-by-side video: camera crop | reference | simulation, the two bodies rendered with MuJoCo.

The humanoid (pacerplus.body.humanoid) stands on the run's terrain; each frame sets its qpos
(the reference through `qpos_from_frame`, the simulation from sim.npz) and renders with a free
camera following the pelvis from the side. Camera crops come from the log's camera_image
component, cut around the pedestrian's keypoint box at log rate and held for the 30 Hz frames
between (a grey panel where no crop exists). Encoded as H.264 MP4 with imageio-ffmpeg.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import mujoco
import numpy as np

from pacerplus.core.artefacts import write_bytes
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import build_humanoid_spec


@dataclass(frozen=True)
class VideoConfig:
    panel_width: int
    panel_height: int
    max_seconds: float
    camera_distance: float
    crop_margin: float  # fraction of the box size added on each side of a camera crop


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


def crop_box(image: np.ndarray, box: np.ndarray, margin: float, size: tuple[int, int]) -> np.ndarray:
    """The pedestrian's box (x0, y0, x1, y1) grown by `margin`, letterboxed into `size` (w, h)."""
    w, h = size
    x0, y0, x1, y1 = (float(v) for v in box)
    mx, my = margin * (x1 - x0), margin * (y1 - y0)
    H, W = image.shape[:2]
    a, b = int(max(0, np.floor(x0 - mx))), int(max(0, np.floor(y0 - my)))
    c, d = int(min(W, np.ceil(x1 + mx))), int(min(H, np.ceil(y1 + my)))
    panel = np.full((h, w, 3), 40, np.uint8)
    if c <= a or d <= b:
        return panel
    crop = image[b:d, a:c]
    scale = min(w / crop.shape[1], h / crop.shape[0])
    cw, ch = max(1, int(crop.shape[1] * scale)), max(1, int(crop.shape[0] * scale))
    resized = cv2.resize(crop, (cw, ch), interpolation=cv2.INTER_AREA)
    ox, oy = (w - cw) // 2, (h - ch) // 2
    panel[oy : oy + ch, ox : ox + cw] = resized
    return panel


def camera_crops(
    log_dir: Path, segment: str, stamps: np.ndarray, cameras: np.ndarray, boxes: np.ndarray, margin: float, size: tuple[int, int]
) -> dict[int, np.ndarray]:
    """timestamp_micros -> crop panel for the keypoint frames, streamed from the log's camera_image."""
    from pacerplus.io.waymo.reader import SegmentReader
    from pacerplus.io.waymo.schema import CAMERA, component

    reader = SegmentReader(log_dir, segment)
    if not reader.has("camera_image"):
        return {}
    want = {int(s): (int(c), b) for s, c, b in zip(stamps, cameras, boxes) if c >= 0 and np.all(np.isfinite(b))}
    image_col = component("camera_image").col("image")
    crops: dict[int, np.ndarray] = {}
    for ts, rows in reader.iter_frames("camera_image", columns=[CAMERA, image_col]):
        if ts not in want:
            continue
        cam, box = want[ts]
        names = rows.column(CAMERA).to_pylist()
        if cam not in names:
            continue
        jpeg = rows.column(image_col)[names.index(cam)].as_py()
        bgr = cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR)
        if bgr is None:
            continue
        crops[ts] = crop_box(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), box, margin, size)
    return crops


def held_panels(frame_t: np.ndarray, crop_t: np.ndarray, crops: list[np.ndarray], blank: np.ndarray) -> list[np.ndarray]:
    """For each 30 Hz frame the latest crop at or before it (or `blank` before the first)."""
    order = np.argsort(crop_t)
    crop_t = np.asarray(crop_t, float)[order]
    crops = [crops[i] for i in order]
    idx = np.searchsorted(crop_t, np.asarray(frame_t, float) + 1e-6, side="right") - 1
    return [crops[i] if i >= 0 else blank for i in idx]


def encode_mp4(path: Path, frames: list[np.ndarray], fps: float = 30.0) -> Path:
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
