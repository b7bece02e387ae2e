"""Frames of a video file (mp4 / avi / mov / anything OpenCV's FFmpeg reads) or of a folder of images,
streamed one at a time and put on the log's 30 Hz time base.

`ticks(source, start, end)` yields per 30 Hz tick the source frame nearest in time (a 60 fps video
uses every other frame, a 10 fps one shows each frame on three ticks); frames no tick uses are
decoded and skipped. Only one decoded frame is held at a time.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # FFmpeg's own stderr lines: the error line says it
import cv2  # noqa: E402
import numpy as np

from pacerplus.core.errors import InputError, UsageError

LOG_HZ = 30.0
FPS_RANGE = (5.0, 60.0)
SIZE_MIN = (320, 240)
SIZE_MAX = (4096, 2304)  # the long and short side of 4K UHD / DCI, either orientation
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp")


@dataclass
class VideoSource:
    path: Path
    fps: float
    width: int
    height: int
    frames: int  # frame count (the container's estimate for a video file)
    _files: list[Path] | None = None

    def iter_frames(self) -> Iterator[tuple[int, np.ndarray]]:
        """(index, RGB image) in order; stops at the first frame that does not decode."""
        if self._files is not None:
            for i, f in enumerate(self._files):
                img = cv2.imread(str(f), cv2.IMREAD_COLOR)
                if img is None:
                    raise InputError(f"{f}: image does not decode")
                if img.shape[:2] != (self.height, self.width):
                    raise InputError(f"{f}: image is {img.shape[1]}x{img.shape[0]}, the folder's first is "
                                     f"{self.width}x{self.height}")
                yield i, cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
            return
        cap = cv2.VideoCapture(str(self.path))
        try:
            i = 0
            while True:
                ok, img = cap.read()
                if not ok or img is None:
                    return
                yield i, cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
                i += 1
        finally:
            cap.release()


def open_source(path: str | Path, fps: float | None = None) -> VideoSource:
    """The video or frame folder at `path`, checked: readable, not empty, a size and rate we take."""
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: video not found")
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise InputError(f"{p}: no frames in the folder (expected {', '.join(IMAGE_SUFFIXES)} files)")
        if fps is None:
            raise UsageError(f"{p}: a folder of frames has no frame rate: give --fps")
        first = cv2.imread(str(files[0]), cv2.IMREAD_COLOR)
        if first is None:
            raise InputError(f"{files[0]}: image does not decode")
        src = VideoSource(p, float(fps), first.shape[1], first.shape[0], len(files), files)
    else:
        cap = cv2.VideoCapture(str(p))
        try:
            if not cap.isOpened():
                raise InputError(f"{p}: not a readable video (OpenCV/FFmpeg cannot open it)")
            ok, first = cap.read()
            if not ok or first is None:
                raise InputError(f"{p}: the video has no decodable frame (empty or corrupt)")
            rate = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
            count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        finally:
            cap.release()
        if fps is not None:
            rate = float(fps)
        if not rate > 0:
            raise InputError(f"{p}: the video does not say its frame rate: give --fps")
        src = VideoSource(p, rate, first.shape[1], first.shape[0], max(count, 1))
    if not FPS_RANGE[0] <= src.fps <= FPS_RANGE[1]:
        raise UsageError(f"{p}: {src.fps:g} fps: expected {FPS_RANGE[0]:g}-{FPS_RANGE[1]:g} fps (use --fps to override)")
    long_side, short_side = max(src.width, src.height), min(src.width, src.height)
    if long_side < SIZE_MIN[0] or short_side < SIZE_MIN[1] or long_side > SIZE_MAX[0] or short_side > SIZE_MAX[1]:
        raise InputError(f"{p}: {src.width}x{src.height} frames: expected {SIZE_MIN[0]}x{SIZE_MIN[1]} up to "
                         f"{SIZE_MAX[0]}x{SIZE_MAX[1]}")
    return src


def tick_window(src: VideoSource, start: float | None, end: float | None) -> tuple[float, float]:
    """[start, end) seconds of the video to import, checked against each other and the video."""
    t0 = 0.0 if start is None else float(start)
    duration = src.frames / src.fps
    t1 = duration if end is None else float(end)
    if t0 < 0:
        raise UsageError(f"--start {t0:g}: expected 0 or more seconds")
    if end is not None and t1 <= t0:
        raise UsageError(f"--end {t1:g} is not after --start {t0:g}")
    if t0 >= duration:
        raise UsageError(f"--start {t0:g}: the video is only {duration:.2f} s long")
    return t0, t1


def ticks(src: VideoSource, start: float, end: float) -> Iterator[tuple[list[int], int, float, np.ndarray]]:
    """Per source frame used: (the 30 Hz ticks it shows, its index, its time s, RGB image).

    Tick k is at start + k / 30 and shows the source frame nearest in time."""
    k = 0
    last: tuple[int, float, np.ndarray] | None = None
    for i, img in src.iter_frames():
        t = i / src.fps
        nxt = (i + 1) / src.fps
        mine = []
        while start + k / LOG_HZ < end:
            tk = start + k / LOG_HZ
            if tk >= 0.5 * (t + nxt):  # nearer the next frame (ties to the later one)
                break
            if tk >= t - 0.5 / src.fps:
                mine.append(k)
            k += 1
        if mine:
            yield mine, i, t, img
        last = (i, t, img)
        if start + k / LOG_HZ >= end:
            return
    # the last frame also shows the ticks of its own frame interval that fall after its midpoint
    if last is not None:
        i, t, img = last
        rest = []
        while start + k / LOG_HZ < min(end, t + 1.0 / src.fps):
            rest.append(k)
            k += 1
        if rest:
            yield rest, i, t, img
