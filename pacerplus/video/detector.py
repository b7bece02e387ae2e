"""Person boxes in a frame from the shipped BlazePose person detector (ONNX, onnxruntime).

The detector sees a 224 x 224 letterboxed square; people smaller than about a fifth of that
square are missed, so a frame is searched in windows: `scan_windows` covers the (downscaled)
frame with overlapping squares from its short side down to `min_window` px (half-overlapping,
so every person small enough for a size lies wholly inside one window of it), and a tracked
person is looked for each frame in one window twice their height around where they are predicted
(`around`: a wider one also holds the people near them, and the detector then reports only the
most prominent person, losing one who walks past another). Each
detection's whole-body circle (hips' midpoint and radius, pacerplus/video/anchors.py) becomes an
upright box: 2 radii tall with `BODY_WIDTH_RATIO` radii wide, its bottom at the feet.
Detections from all windows are merged by non-maximum suppression.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from pacerplus.core.onnx import open_session
from pacerplus.core.paths import MODELS_DIR
from pacerplus.video import anchors as anc

DETECTOR_MODEL = MODELS_DIR / "blazepose_detector.onnx"
MIN_SCORE = 0.3  # detections below are dropped (a track may continue on one down to this)
BIRTH_SCORE = 0.5  # a new track needs a detection at least this sure (tracker hysteresis)
NMS_IOU = 0.35  # person boxes overlapping more are one detection
BODY_WIDTH_RATIO = 0.75  # person box width / body radius (box height = 2 radii)
MIN_WINDOW = 180  # px of the detection image: the smallest scan window (people down to ~50 px)
WINDOW_STEP = 0.5  # ratio between successive scan window sizes (a size finds people 1/3.5-1/1.5 of it)
FINE_WINDOW = 240  # scan windows smaller than this are the fine level (`ScanSchedule`)
OVERHANG = 0.25  # share of a window that may lie past the image's border (black): people cut by it
AROUND_SCALE = 2.0  # window around a tracked person / their height
DUPLICATE_IOU = 0.6  # tight boxes overlapping more are the same person (the better detection kept)
CONTAINED = 0.8  # a box with this share inside a nearer person's box is dropped (their legs)
EDGE_TOLERANCE = 0.15  # a detection may stick out of its window by this share of its radius


@dataclass(frozen=True)
class Detections:
    """Person detections in image pixels: boxes [N, 4] (x0, y0, x1, y1), scores [N], circles [N, 3]."""

    boxes: np.ndarray
    scores: np.ndarray
    circles: np.ndarray

    @classmethod
    def empty(cls) -> Detections:
        return cls(np.zeros((0, 4)), np.zeros(0), np.zeros((0, 3)))

    def __len__(self) -> int:
        return len(self.scores)

    def scaled(self, s: float) -> Detections:
        return Detections(self.boxes * s, self.scores, self.circles * s)


def circle_boxes(circles: np.ndarray) -> np.ndarray:
    """Upright person boxes [N, 4] from body circles [N, 3] (x, y, r)."""
    x, y, r = circles[:, 0], circles[:, 1], circles[:, 2]
    half_w = 0.5 * BODY_WIDTH_RATIO * r
    return np.stack([x - half_w, y - r, x + half_w, y + r], axis=1)


def scan_windows(width: int, height: int, min_window: int = MIN_WINDOW, step: float = WINDOW_STEP,
                 overhang: float = OVERHANG) -> list[tuple[int, int, int]]:
    """Square windows (x0, y0, size) covering a width x height image at every size from its short
    side down to `min_window`, each size's windows half-overlapping; below the short side the
    outermost windows reach `overhang` of their size past the image's border, so a person cut by
    the border sits inside a window rather than at its edge (the detector misses people there)."""
    out = []
    size = float(min(width, height))
    while True:
        s = int(round(size))
        pad = 0 if s >= min(width, height) else int(round(overhang * s))
        out += [(x, y, s) for y in _starts(height, s, pad) for x in _starts(width, s, pad)]
        if s <= min_window:
            break
        size = max(size * step, min_window)
    return out


def _starts(length: int, size: int, pad: int = 0) -> list[int]:
    lo, hi = -pad, length - size + pad
    if hi <= lo:
        return [int(round((length - size) / 2))]
    n = int(np.ceil((hi - lo) / (size / 2))) + 1
    return [int(round(v)) for v in np.linspace(lo, hi, n)]


class PersonDetector:
    """onnxruntime session of the detector; `detect(image, windows)` -> Detections."""

    def __init__(self, model: str | Path = DETECTOR_MODEL, threads: int = 1, min_score: float = MIN_SCORE) -> None:
        self.session = open_session(model, threads, "person detector model not found "
                                    "(scripts/convert_blazepose_detector.sh makes it)")
        self.input_name = self.session.get_inputs()[0].name
        self.anchors = anc.ssd_anchors()
        self.min_score = float(min_score)
        self.calls = 0

    def detect_window(self, image: np.ndarray, window: tuple[int, int, int]) -> Detections:
        """Detections of one square window (x0, y0, size) of an RGB image (outside the image: black)."""
        x0, y0, size = (int(v) for v in window)
        h, w = image.shape[:2]
        crop = np.zeros((size, size, 3), np.uint8)
        cx0, cy0, cx1, cy1 = max(x0, 0), max(y0, 0), min(x0 + size, w), min(y0 + size, h)
        if cx1 <= cx0 or cy1 <= cy0:
            return Detections.empty()
        crop[cy0 - y0:cy1 - y0, cx0 - x0:cx1 - x0] = image[cy0:cy1, cx0:cx1]
        interp = cv2.INTER_AREA if size > anc.INPUT_SIZE else cv2.INTER_LINEAR
        x = cv2.resize(crop, (anc.INPUT_SIZE, anc.INPUT_SIZE), interpolation=interp)
        x = (x.astype(np.float32) / 127.5 - 1.0)[None]
        raw_boxes, raw_scores = self.session.run(None, {self.input_name: x})
        self.calls += 1
        _, kp, scores = anc.decode(raw_boxes, raw_scores, self.anchors)
        keep = scores >= self.min_score
        if not keep.any():
            return Detections.empty()
        circles = anc.body_circles(kp[keep]) * size + np.array([x0, y0, 0.0])
        scores = scores[keep]
        boxes = circle_boxes(circles)
        # a person cut by the window's border (not the image's) is found whole in another window
        tol = EDGE_TOLERANCE * circles[:, 2:3]
        lo = np.array([x0 if x0 > 0 else -np.inf, y0 if y0 > 0 else -np.inf])
        hi = np.array([x0 + size if x0 + size < w else np.inf, y0 + size if y0 + size < h else np.inf])
        inside = (boxes[:, :2] >= lo - tol).all(1) & (boxes[:, 2:] <= hi + tol).all(1)
        return _nms(Detections(boxes[inside], scores[inside], circles[inside]))

    def detect(self, image: np.ndarray, windows: list[tuple[int, int, int]]) -> Detections:
        """Detections of every window, merged (NMS)."""
        found = [self.detect_window(image, win) for win in windows]
        found = [d for d in found if len(d)]
        if not found:
            return Detections.empty()
        return _nms(Detections(np.concatenate([d.boxes for d in found]), np.concatenate([d.scores for d in found]),
                               np.concatenate([d.circles for d in found])))


class ScanSchedule:
    """Which scan windows to run on each frame: the coarse levels (windows >= `FINE_WINDOW`) all at
    once every `every` frames, the fine level's many small windows spread round-robin over
    `fine_every` frames (each covered once per period: a few more windows per frame for small, far
    people); the first frame gets every window."""

    def __init__(self, width: int, height: int, every: int, fine_every: int) -> None:
        wins = scan_windows(width, height)
        self.coarse = [w for w in wins if w[2] >= FINE_WINDOW]
        self.fine = [w for w in wins if w[2] < FINE_WINDOW]
        self.every, self.fine_every = max(int(every), 1), max(int(fine_every), 1)
        self._last: int | None = None
        self._fine_next = 0
        self._fine_start: int | None = None

    def windows(self, frame: int) -> list[tuple[int, int, int]]:
        """The scan windows for source frame `frame` (frames in increasing order)."""
        out: list[tuple[int, int, int]] = []
        if self._last is None or frame - self._last >= self.every:
            out += self.coarse
            self._last = frame
        if self.fine:
            if self._fine_start is None:  # the first frame: no one is tracked yet, all of it at once
                self._fine_start, self._fine_next = frame, len(self.fine)
                return out + self.fine
            if frame - self._fine_start >= self.fine_every:
                self._fine_start, self._fine_next = frame, 0
            k = frame - self._fine_start + 1  # frames of this period so far, this one included
            upto = min(len(self.fine), int(np.ceil(len(self.fine) * k / self.fine_every)))
            out += self.fine[self._fine_next:upto]
            self._fine_next = max(self._fine_next, upto)
        return out


def around(box: np.ndarray, scale: float = AROUND_SCALE, min_size: int = anc.INPUT_SIZE // 2) -> tuple[int, int, int]:
    """A square window centred on a person box, `scale` times its height."""
    x0, y0, x1, y1 = (float(v) for v in box)
    size = int(round(max(scale * (y1 - y0), min_size)))
    return int(round(0.5 * (x0 + x1) - size / 2)), int(round(0.5 * (y0 + y1) - size / 2)), size


def worth_refining(d: Detections, tracked: list[np.ndarray]) -> Detections:
    """The detections that may start a track (score >= BIRTH_SCORE) or continue one (overlapping a
    tracked person's predicted box): weak ones elsewhere are not run through the landmark model."""
    if not len(d):
        return d
    keep = d.scores >= BIRTH_SCORE
    if tracked:
        keep |= (anc.iou(d.boxes, np.array(tracked)) > 0.1).any(axis=1)
    return Detections(d.boxes[keep], d.scores[keep], d.circles[keep])


def _nms(d: Detections) -> Detections:
    if len(d) <= 1:
        return d
    keep = anc.nms(d.boxes, d.scores, NMS_IOU)
    return Detections(d.boxes[keep], d.scores[keep], d.circles[keep])


# ---- tight boxes from the landmark model ----------------------------------------------------------

FOOT_LANDMARKS = (27, 28, 29, 30, 31, 32)  # BlazePose ankles, heels, foot tips
LANDMARK_CONF = 0.5  # landmarks below this are not used for the box
SOLE = 0.02  # the sole's height below the lowest foot landmark, share of the box height
HEAD_TOP = 0.06  # the top of the head above the highest face landmark, share of the box height


@dataclass(frozen=True)
class Refined:
    """Tight person boxes [N, 4] from landmarks, whether each one's feet were seen [N] and its
    detection's score [N]."""

    boxes: np.ndarray
    feet: np.ndarray
    scores: np.ndarray


class BoxRefiner:
    """The shipped BlazePose landmark model (keypoints stage's adapter) run on each detection:
    its landmarks give a tight box whose bottom is the feet (the detector's circle is +-15 % off)."""

    def __init__(self, threads: int = 1) -> None:
        from pacerplus.stages.keypoints.adapters import load_model
        from pacerplus.stages.keypoints.predict import KeypointEstimator
        from pacerplus.stages.keypoints.settings import ModelSettings

        self.estimator = KeypointEstimator(load_model(ModelSettings(), threads=threads), batch_size=1)

    def refine(self, image: np.ndarray, d: Detections) -> Refined:
        """Tight boxes of the detections; two that tighten onto one person (a detection of someone
        partly hidden behind another locks onto the nearer one) are one: the better scored kept."""
        if not len(d):
            return Refined(np.zeros((0, 4)), np.zeros(0, bool), np.zeros(0))
        kp = self.estimator.predict(image, d.boxes, 0.25)
        boxes, feet = d.boxes.copy(), np.zeros(len(d), bool)
        for i, (uv, conf) in enumerate(zip(kp.landmarks_uv, kp.landmarks_conf)):
            ok = conf[:33] >= LANDMARK_CONF
            if ok.sum() < 6:
                continue
            pts = uv[:33][ok]
            foot_ok = ok[list(FOOT_LANDMARKS)]
            y_top = float(pts[:, 1].min())
            y_feet = float(uv[list(FOOT_LANDMARKS), 1][foot_ok].max()) if foot_ok.any() else float(d.boxes[i, 3])
            h = max(y_feet - y_top, 1.0)
            boxes[i] = (pts[:, 0].min() - 0.04 * h, y_top - HEAD_TOP * h, pts[:, 0].max() + 0.04 * h,
                        y_feet + SOLE * h)
            feet[i] = bool(foot_ok.sum() >= 2)
        keep = np.sort(anc.nms(boxes, d.scores, DUPLICATE_IOU))
        keep = keep[~_inside_nearer(boxes[keep])]
        return Refined(boxes[keep], feet[keep], d.scores[keep])


def _inside_nearer(boxes: np.ndarray) -> np.ndarray:
    """[N] bool: the box lies mostly (`CONTAINED`) inside a taller box reaching lower in the image
    (a nearer person): a detection of that person's legs, or someone hidden behind them."""
    n = len(boxes)
    out = np.zeros(n, bool)
    if n < 2:
        return out
    x0 = np.maximum(boxes[:, None, 0], boxes[None, :, 0])
    y0 = np.maximum(boxes[:, None, 1], boxes[None, :, 1])
    x1 = np.minimum(boxes[:, None, 2], boxes[None, :, 2])
    y1 = np.minimum(boxes[:, None, 3], boxes[None, :, 3])
    inter = np.clip(x1 - x0, 0, None) * np.clip(y1 - y0, 0, None)
    area = np.maximum((boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1]), 1e-9)
    h = boxes[:, 3] - boxes[:, 1]
    nearer = (h[None, :] > 1.2 * h[:, None]) & (boxes[None, :, 3] >= boxes[:, None, 3])
    return ((inter / area[:, None] >= CONTAINED) & nearer).any(axis=1)
