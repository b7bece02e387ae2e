"""Overlay pictures: the 24 joints drawn on the image, coloured by confidence (red 0 -> green 1)."""

from __future__ import annotations

import cv2
import numpy as np

from pacerplus.body.skeleton import SKELETON


def confidence_colour(conf: float) -> tuple[int, int, int]:
    """RGB from red (confidence 0) through yellow to green (confidence 1)."""
    c = float(np.clip(conf, 0.0, 1.0))
    return (int(255 * min(1.0, 2 * (1 - c))), int(255 * min(1.0, 2 * c)), 0)


def draw_skeleton(image: np.ndarray, uv: np.ndarray, conf: np.ndarray, box: np.ndarray | None = None) -> np.ndarray:
    """A copy of `image` (RGB uint8) with bones, joints coloured by confidence, and the box."""
    out = np.ascontiguousarray(image.copy())
    scale = max(1, int(round(max(out.shape[:2]) / 400)))
    if box is not None:
        x0, y0, x1, y1 = (int(round(v)) for v in box)
        cv2.rectangle(out, (x0, y0), (x1, y1), (80, 160, 255), scale, cv2.LINE_AA)
    pts = np.round(uv).astype(int)
    for j, p in enumerate(SKELETON.parents):
        if p >= 0:
            col = confidence_colour(min(conf[j], conf[p]))
            cv2.line(out, tuple(pts[p]), tuple(pts[j]), col, scale, cv2.LINE_AA)
    for j in range(len(pts)):
        cv2.circle(out, tuple(pts[j]), 2 * scale + 1, confidence_colour(conf[j]), -1, cv2.LINE_AA)
        cv2.circle(out, tuple(pts[j]), 2 * scale + 1, (0, 0, 0), 1, cv2.LINE_AA)
    return out


def crop_view(image: np.ndarray, window: tuple[float, float, float, float]) -> tuple[np.ndarray, np.ndarray]:
    """The part of `image` inside window (x0, y0, x1, y1), clipped, and its top-left offset (u, v)."""
    H, W = image.shape[:2]
    x0, y0 = max(0, int(np.floor(window[0]))), max(0, int(np.floor(window[1])))
    x1, y1 = min(W, int(np.ceil(window[2]))), min(H, int(np.ceil(window[3])))
    if x1 <= x0 or y1 <= y0:
        return image, np.zeros(2)
    return image[y0:y1, x0:x1], np.array([x0, y0], float)


def enlarged(image: np.ndarray, min_height: int = 320) -> tuple[np.ndarray, int]:
    """`image` scaled up by an integer factor to at least `min_height` rows, and the factor."""
    factor = max(1, int(np.ceil(min_height / max(image.shape[0], 1))))
    if factor == 1:
        return image, 1
    return cv2.resize(image, (image.shape[1] * factor, image.shape[0] * factor), interpolation=cv2.INTER_LINEAR), factor
