"""The side-by-side video: camera crop | reference | simulation, the two bodies rendered with MuJoCo.

The bodies, labels and the H.264 encoding are pacerplus.motion.render's (`BodyRenderer`, `label`,
`encode_mp4`, `terrain_window`; `pacerplus track` renders with them too): each frame sets the
humanoid's qpos (the reference through `qpos_from_frame`, the simulation from sim.npz). Camera crops come from the log's camera_image
component, cut around the pedestrian's keypoint box at log rate and held for the 30 Hz frames
between (a grey panel where no crop exists). Encoded as H.264 MP4 with imageio-ffmpeg.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pacerplus.motion.render import BodyRenderer, encode_mp4, label, terrain_window

__all__ = ["BodyRenderer", "VideoConfig", "camera_crops", "crop_box", "encode_mp4", "held_panels", "label", "terrain_window"]


@dataclass(frozen=True)
class VideoConfig:
    panel_width: int
    panel_height: int
    max_seconds: float
    camera_distance: float
    crop_margin: float  # fraction of the box size added on each side of a camera crop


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
