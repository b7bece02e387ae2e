"""Camera images of a log, decoded with every check `run` relies on.

A JPEG has no checksum: corrupt bytes inside one often still decode, libjpeg printing a
"Corrupt JPEG data: ..." warning to the process's stderr and filling the damaged blocks with
garbage. `decode_checked` captures those warnings (file descriptor 2 is redirected to a
temporary file around the decode; call it from one thread at a time) and treats them like a
failed decode. A frame is bad for one of `IMAGE_PROBLEMS`; the caller skips and counts it.
"""

from __future__ import annotations

import os
import tempfile
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import cv2
import numpy as np

# Why a camera frame is unusable, in the order messages list them.
IMAGE_PROBLEMS = ("missing", "empty", "undecodable", "decoder_warning", "wrong_size")
# Decoder messages that say nothing about the pixels (colour-profile notes, an unknown header version).
BENIGN = ("libpng warning: iCCP:", "libpng warning: sRGB:", "Warning: unknown JFIF revision")
_LOCK = threading.Lock()


@dataclass(frozen=True)
class DecodedImage:
    """An RGB image [H, W, 3] uint8, or None with the problem and its detail."""

    image: np.ndarray | None
    problem: str | None = None
    detail: str = ""


@contextmanager
def _stderr_captured() -> Iterator[list[str]]:
    """Collect what native code writes to file descriptor 2 inside the block (into the list)."""
    out: list[str] = []
    with _LOCK, tempfile.TemporaryFile() as tmp:
        try:
            saved = os.dup(2)
        except OSError:  # no stderr at all: nothing to capture
            yield out
            return
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.append(tmp.read().decode("utf-8", "replace"))


def decode_checked(data: bytes | None, size: tuple[int, int] | None = None) -> DecodedImage:
    """Decode camera image bytes (JPEG/PNG) to RGB, or say why the frame is unusable.

    `size` = (width, height) of the camera calibration: an image of another size is
    'wrong_size' (a 1x1 placeholder would otherwise give silent zero confidences).
    """
    if not data:
        return DecodedImage(None, "empty", "0 bytes")
    with _stderr_captured() as messages:
        try:
            bgr = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        except cv2.error as exc:
            bgr, messages[:0] = None, [str(exc).strip().splitlines()[-1]]
    lines = [ln.strip() for m in messages for ln in m.splitlines() if ln.strip()]
    warning = " ".join(ln for ln in lines if not ln.startswith(BENIGN))
    if bgr is None:
        return DecodedImage(None, "undecodable", f"not a decodable JPEG/PNG ({len(data)} bytes)")
    if warning:
        return DecodedImage(None, "decoder_warning", f"decoder warning: {warning[:160]}")
    h, w = bgr.shape[:2]
    if size is not None and (w, h) != tuple(size):
        return DecodedImage(None, "wrong_size", f"{w}x{h} image, calibration says {size[0]}x{size[1]}")
    return DecodedImage(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


def problem_counts(problems: dict[str, int] | None = None) -> dict[str, int]:
    """Every problem of `IMAGE_PROBLEMS` with its count (0 where none), in that order."""
    problems = problems or {}
    return {p: int(problems.get(p, 0)) for p in IMAGE_PROBLEMS}


def format_counts(counts: dict[str, int]) -> str:
    """'undecodable 3, wrong_size 1' (non-zero counts only), or 'none'."""
    return ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
