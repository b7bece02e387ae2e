"""A track's boxes on the log's 30 Hz ticks: 2D boxes (gaps bridged) and 3D boxes on the ground plane.

3D position: the bottom centre of the 2D box (the feet) back-projected onto flat ground, pushed
back along the view by half a nominal body depth (the box bottom is the nearest foot), interpolated
over frames where the feet were not seen, resampled to the ticks and smoothed (Savitzky-Golay over
`SMOOTH_S`). Size: a nominal body (`NOMINAL_SIZE`). Heading: the direction of motion where the
person moves faster than `MIN_SPEED`, held from the nearest such tick elsewhere (facing the camera
when they never move). All estimated from the video, not measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import savgol_filter

from pacerplus.video.camera import Camera
from pacerplus.video.tracker import Track

NOMINAL_SIZE = (0.6, 0.6, 1.70)  # length (along the heading), width, height (m)
SMOOTH_S = 0.7  # s: smoothing window of the ground trajectory
MIN_SPEED = 0.3  # m/s: slower than this, the heading is held


@dataclass(frozen=True)
class TrackBoxes:
    """Per tick of the track's span: tick index [T], 2D box [T, 4], bridged [T], centre [T, 3],
    heading [T], velocity [T, 3]."""

    ticks: np.ndarray
    box2d: np.ndarray
    bridged: np.ndarray
    centre: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray


def track_boxes(track: Track, tick_frame: np.ndarray, tick_time: np.ndarray, frame_time: dict[int, float],
                cam: Camera, size: tuple[float, float, float] = NOMINAL_SIZE) -> TrackBoxes:
    """The track's boxes on every tick between its first and last detection (tick_frame [K]: the
    source frame each tick shows; tick_time [K] s)."""
    frames = np.array(sorted(track.boxes))
    times = np.array([frame_time[int(f)] for f in frames])
    boxes = np.array([track.boxes[int(f)] for f in frames])
    feet = np.array([track.feet[int(f)] for f in frames])
    span = np.flatnonzero((tick_frame >= frames[0]) & (tick_frame <= frames[-1]))
    tt = tick_time[span]
    tf = np.array([frame_time[int(f)] for f in tick_frame[span]])
    # 2D: the box of the frame the tick shows; frames the tracker bridged are interpolated
    box2d = np.stack([np.interp(tf, times, boxes[:, c]) for c in range(4)], axis=1)
    bridged = ~np.isin(tick_frame[span], frames)
    # 3D: feet on the ground, then to the ticks' times, smoothed
    use = feet if feet.sum() >= 2 else np.ones(len(frames), bool)
    u = 0.5 * (boxes[use, 0] + boxes[use, 2])
    ground, ok = cam.ground_points(u, boxes[use, 3])
    ground = ground[ok]
    t_ground = times[use][ok]
    if len(ground) == 0:  # feet above the horizon throughout: nothing on the ground to place
        ground, t_ground = np.array([[np.nan, np.nan, 0.0]]), times[:1]
    horiz = ground[:, :2] / np.maximum(np.linalg.norm(ground[:, :2], axis=1, keepdims=True), 1e-6)
    xy = ground[:, :2] + horiz * size[0] / 2
    pos = np.stack([np.interp(tt, t_ground, xy[:, 0]), np.interp(tt, t_ground, xy[:, 1])], axis=1)
    window = _odd(SMOOTH_S * _rate(tt))
    if len(pos) > window:
        pos = savgol_filter(pos, window, 2, axis=0, mode="interp")
    vel = np.gradient(pos, tt, axis=0) if len(pos) > 1 else np.zeros_like(pos)
    speed = np.linalg.norm(vel, axis=1)
    heading = np.arctan2(vel[:, 1], vel[:, 0])
    moving = speed >= MIN_SPEED
    if moving.any():
        idx = np.flatnonzero(moving)
        nearest = idx[np.abs(np.arange(len(tt))[:, None] - idx[None, :]).argmin(axis=1)]
        heading = heading[nearest]
    else:
        heading = np.arctan2(-pos[:, 1], -pos[:, 0])  # facing the camera
    centre = np.column_stack([pos, np.full(len(pos), size[2] / 2)])
    velocity = np.column_stack([vel, np.zeros(len(vel))])
    return TrackBoxes(span, box2d, bridged, centre, heading, velocity)


def _rate(t: np.ndarray) -> float:
    return 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 30.0


def _odd(n: float) -> int:
    k = max(int(round(n)), 3)
    return k if k % 2 else k + 1
