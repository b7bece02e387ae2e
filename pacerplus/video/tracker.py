"""Multi-person tracking in the image: a constant-velocity Kalman filter per person on (box centre x,
box bottom y, box height) and Hungarian assignment (scipy.optimize.linear_sum_assignment).

Rules (`TrackerSettings`): a track is born from an unmatched detection scoring at least
`birth_score` (a live track is matched to weaker ones too: hysteresis) and confirmed after
`confirm_hits` hits within its first `confirm_window` frames (else dropped); a confirmed track
missed for up to `max_gap_s` keeps its id and is matched again with a gate that widens with the
time missed (a person hidden by a car or another person comes back under the same id); after
that it ends. Tracks with fewer than `min_track_s` of hits are dropped at the end. Ids are
numbered in order of first appearance, so a rerun gives the same ids.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from pacerplus.video.anchors import iou
from pacerplus.video.detector import BIRTH_SCORE


@dataclass(frozen=True)
class TrackerSettings:
    confirm_hits: int = 3
    birth_score: float = BIRTH_SCORE  # a detection starting a track must score this (matching: any)
    confirm_window: int = 5  # frames
    max_gap_s: float = 1.5  # a track missed longer ends
    min_track_s: float = 0.5  # hits needed for a track to be kept
    min_iou: float = 0.2  # matching a track seen last frame
    jump_sigma: float = 5.0  # a confirmed track takes no box whose bottom is this many sigma off
    jump_check_s: float = 0.1  # ... when seen this recently (after a gap, the gap gate decides)
    size_coast_s: float = 0.1  # s: the box height's velocity is extrapolated this long at most
    gap_gate: float = 0.6  # matching after a gap: centre distance / box height, plus 1 per s missed
    accel_noise: float = 0.5  # process noise: box heights per s^2
    meas_noise: float = 0.03  # measurement noise: box heights


@dataclass
class Track:
    """One person: per frame index the measured box [4] and whether the feet were seen."""

    uid: int
    x: np.ndarray  # Kalman state [cx, bottom, h, vcx, vbottom, vh]
    P: np.ndarray
    aspect: float  # box width / height (running mean)
    last_time: float
    hits: int = 1
    age_frames: int = 1
    confirmed: bool = False
    boxes: dict[int, np.ndarray] = field(default_factory=dict)
    feet: dict[int, bool] = field(default_factory=dict)

    def predicted_box(self) -> np.ndarray:
        cx, bottom, h = self.x[:3]
        w = self.aspect * h
        return np.array([cx - w / 2, bottom - h, cx + w / 2, bottom])


def _measure(box: np.ndarray) -> np.ndarray:
    return np.array([0.5 * (box[0] + box[2]), box[3], box[3] - box[1]])


class Tracker:
    """Feed `update(frame_index, time_s, boxes, feet, scores)` per frame in time order; `tracks()` at the end."""

    def __init__(self, settings: TrackerSettings = TrackerSettings()) -> None:
        self.s = settings
        self.active: list[Track] = []
        self.finished: list[Track] = []
        self._next = 0

    def predicted_boxes(self, time_s: float) -> list[np.ndarray]:
        """Predicted boxes [4] of the live tracks at `time_s` (the state is not changed)."""
        out = []
        for t in self.active:
            x = self._predicted(t, time_s)[0]
            w = t.aspect * x[2]
            out.append(np.array([x[0] - w / 2, x[1] - x[2], x[0] + w / 2, x[1]]))
        return out

    def _predicted(self, t: Track, time_s: float) -> tuple[np.ndarray, np.ndarray]:
        dt = time_s - t.last_time
        F = np.eye(6)
        F[:3, 3:] = np.eye(3) * dt
        F[2, 5] = min(dt, self.s.size_coast_s)  # a missed person's size is not extrapolated
        q = (self.s.accel_noise * max(t.x[2], 1.0)) ** 2
        G = np.vstack([np.eye(3) * dt * dt / 2, np.eye(3) * dt])
        return F @ t.x, F @ t.P @ F.T + G @ G.T * q

    def update(self, frame: int, time_s: float, boxes: np.ndarray, feet: np.ndarray,
               scores: np.ndarray | None = None) -> None:
        """One frame's detections: boxes [N, 4], feet seen [N], detector scores [N] (None: all sure)."""
        boxes = np.asarray(boxes, float).reshape(-1, 4)
        scores = np.ones(len(boxes)) if scores is None else np.asarray(scores, float).reshape(-1)
        preds = [self._predicted(t, time_s) for t in self.active]
        pred_boxes = []
        for t, (x, _) in zip(self.active, preds):
            w = t.aspect * x[2]
            pred_boxes.append([x[0] - w / 2, x[1] - x[2], x[0] + w / 2, x[1]])
        cost = np.full((len(self.active), len(boxes)), 1e6)
        if len(self.active) and len(boxes):
            ov = iou(np.array(pred_boxes), boxes)
            for i, t in enumerate(self.active):
                missed = time_s - t.last_time
                for j in range(len(boxes)):
                    if t.confirmed and missed <= self.s.jump_check_s and self._jump(t, preds[i], boxes[j]):
                        continue  # bottom or height off the prediction: another person's legs mixed in
                    if ov[i, j] >= self.s.min_iou:
                        cost[i, j] = 1.0 - ov[i, j]
                    elif t.confirmed:  # after a gap (or a fast move): by distance, gate widening with time
                        m = _measure(boxes[j])
                        d = np.hypot(m[0] - preds[i][0][0], m[1] - preds[i][0][1]) / max(preds[i][0][2], 1.0)
                        size = abs(np.log(max(m[2], 1.0) / max(preds[i][0][2], 1.0)))
                        if d <= self.s.gap_gate + missed and size < 0.4:
                            cost[i, j] = 1.0 + d
        rows, cols = linear_sum_assignment(cost) if cost.size else (np.zeros(0, int), np.zeros(0, int))
        matched_t, matched_d = set(), set()
        for i, j in zip(rows, cols):
            if cost[i, j] >= 1e6:
                continue
            self._correct(self.active[i], preds[i], boxes[j], frame, time_s, bool(feet[j]))
            matched_t.add(i)
            matched_d.add(j)
        keep = []
        for i, t in enumerate(self.active):
            if i not in matched_t:
                t.age_frames += 1
                if not t.confirmed and t.age_frames >= self.s.confirm_window:
                    continue  # never confirmed: dropped
                if t.confirmed and time_s - t.last_time > self.s.max_gap_s:
                    self.finished.append(t)
                    continue
            keep.append(t)
        self.active = keep
        for j in range(len(boxes)):
            if j not in matched_d and scores[j] >= self.s.birth_score:
                self._birth(boxes[j], frame, time_s, bool(feet[j]))

    def _jump(self, t: Track, pred: tuple[np.ndarray, np.ndarray], box: np.ndarray) -> bool:
        """Whether a box's bottom is further from the track's prediction than `jump_sigma` standard
        deviations of the innovation (a person walking behind another gets the nearer one's legs:
        their box bottom drops by a fifth of their height within a few frames; the top is not
        checked, raised arms move it)."""
        x, P = pred
        z = _measure(box)
        var = P[1, 1] + (self.s.meas_noise * max(z[2], 1.0)) ** 2
        return (z[1] - x[1]) ** 2 > self.s.jump_sigma ** 2 * var

    def _birth(self, box: np.ndarray, frame: int, time_s: float, feet: bool) -> None:
        m = _measure(box)
        P = np.diag(np.concatenate([(np.full(3, self.s.meas_noise) * m[2]) ** 2, np.full(3, (0.5 * m[2]) ** 2)]))
        t = Track(uid=self._next, x=np.concatenate([m, np.zeros(3)]), P=P,
                  aspect=float((box[2] - box[0]) / max(m[2], 1.0)), last_time=time_s)
        t.boxes[frame], t.feet[frame] = box.copy(), feet
        self._next += 1
        self.active.append(t)

    def _correct(self, t: Track, pred: tuple[np.ndarray, np.ndarray], box: np.ndarray, frame: int, time_s: float,
                 feet: bool) -> None:
        x, P = pred
        z = _measure(box)
        H = np.hstack([np.eye(3), np.zeros((3, 3))])
        R = np.eye(3) * (self.s.meas_noise * max(z[2], 1.0)) ** 2
        S = H @ P @ H.T + R
        K = P @ H.T @ np.linalg.inv(S)
        t.x = x + K @ (z - H @ x)
        t.P = (np.eye(6) - K @ H) @ P
        t.aspect = 0.8 * t.aspect + 0.2 * float((box[2] - box[0]) / max(z[2], 1.0))
        t.last_time = time_s
        t.hits += 1
        t.age_frames += 1
        if not t.confirmed and t.hits >= self.s.confirm_hits:
            t.confirmed = True
        t.boxes[frame], t.feet[frame] = box.copy(), feet

    def tracks(self, fps: float) -> list[Track]:
        """The kept tracks (confirmed, at least `min_track_s` of hits), ids renumbered 0.. by first frame."""
        done = self.finished + [t for t in self.active if t.confirmed]
        kept = [t for t in done if t.confirmed and len(t.boxes) >= self.s.min_track_s * fps]
        kept.sort(key=lambda t: (min(t.boxes), t.uid))
        for k, t in enumerate(kept):
            t.uid = k
        return kept
