"""Person crops: a box in image pixels -> the model's input window (margin, aspect) and back."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class Crop:
    """An axis-aligned window of the image resampled to the model's input size.

    crop = scale * (image - centre) + (input_w / 2, input_h / 2), with one scale for x and y.
    """

    centre: tuple[float, float]  # window centre in image pixels (u, v)
    scale: float  # crop pixels per image pixel
    input_size: tuple[int, int]  # model input (width, height)

    def matrix(self) -> np.ndarray:
        """[2, 3] affine map image px -> crop px (for cv2.warpAffine)."""
        w, h = self.input_size
        s = self.scale
        return np.array([[s, 0.0, w / 2 - s * self.centre[0]], [0.0, s, h / 2 - s * self.centre[1]]])

    def to_image(self, uv_crop: np.ndarray) -> np.ndarray:
        """Crop pixel coordinates [..., 2] -> image pixel coordinates."""
        w, h = self.input_size
        uv = np.asarray(uv_crop, float)
        return (uv - np.array([w / 2, h / 2])) / self.scale + np.array(self.centre)

    def window(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of the window in image pixels."""
        w, h = self.input_size
        hw, hh = w / (2 * self.scale), h / (2 * self.scale)
        return self.centre[0] - hw, self.centre[1] - hh, self.centre[0] + hw, self.centre[1] + hh


def crop_for_box(box: np.ndarray, input_size: tuple[int, int], margin: float) -> Crop:
    """The window around box (x0, y0, x1, y1): grown to the model's aspect ratio, then by
    `margin` (fraction of its size) on every side."""
    x0, y0, x1, y1 = (float(v) for v in box)
    bw, bh = max(x1 - x0, 1.0), max(y1 - y0, 1.0)
    w, h = input_size
    aspect = w / h
    if bw / bh < aspect:
        bw = bh * aspect
    else:
        bh = bw / aspect
    bh *= 1.0 + 2.0 * margin
    return Crop(centre=((x0 + x1) / 2, (y0 + y1) / 2), scale=h / bh, input_size=(int(w), int(h)))


def extract(image: np.ndarray, crop: Crop) -> np.ndarray:
    """The crop's pixels [h, w, 3] uint8 (outside the image: black, as BlazePose was trained)."""
    w, h = crop.input_size
    return cv2.warpAffine(
        image, crop.matrix(), (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0)
    )


def whole_image_box(shape: tuple[int, ...]) -> np.ndarray:
    """The box covering an image [H, W, ...]."""
    return np.array([0.0, 0.0, float(shape[1]), float(shape[0])])
