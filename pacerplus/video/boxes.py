"""A track's boxes on the log's 30 Hz ticks: 2D boxes (gaps bridged) and 3D boxes on the ground plane.

3D position: the bottom centre of the 2D box (the feet) back-projected onto flat ground, pushed
back along the view by half a nominal body depth (the box bottom is the nearest foot); where that
point lies much farther than the one from the head (the box top's ray meeting the plane at the
nominal height) and the box is cut (the landmark model saw no feet, or the box reaches the image
border: legs hidden by a car, the bottom is its edge) the head's is used; a whole, short person (a
child) keeps the feet's. Interpolated
over frames where neither the feet nor the head placed one, resampled to the ticks and smoothed
(Savitzky-Golay over `SMOOTH_S`). Size: a nominal body (`NOMINAL_SIZE`). Heading: the direction of
motion where the person moves faster than `MIN_SPEED`, held from the nearest such tick elsewhere
(facing the camera when they never move). All estimated from the video, not measured.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import savgol_filter

from pacerplus.video.camera import Camera
from pacerplus.video.detector import HEAD_TOP, SOLE
from pacerplus.video.tracker import Track

NOMINAL_SIZE = (0.6, 0.6, 1.70)  # length (along the heading), width, height (m)
SMOOTH_S = 0.7  # s: smoothing window of the ground trajectory
MIN_SPEED = 0.3  # m/s: slower than this, the heading is held
FEET_FAR_RATIO = 1.65  # feet point this many times as far as the head point: placed from the head
RATIO_FRAMES = 7  # ... that ratio's (and the cut evidence's) running median over this many detections
BORDER_MARGIN = 0.15  # a box nearer the image border than this share of its height is cut by it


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
    xy_all, placed, by_head = ground_xy(boxes, feet, cam, size, RATIO_FRAMES)
    ok = placed & (use | by_head)  # a point from the head needs no feet
    xy, t_ground = xy_all[ok], times[ok]
    if len(xy) == 0:  # feet above the horizon throughout: nothing on the ground to place
        xy, t_ground = np.array([[np.nan, np.nan]]), times[:1]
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


def ground_xy(boxes: np.ndarray, feet: np.ndarray, cam: Camera, size: tuple[float, float, float] = NOMINAL_SIZE,
              window: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body centres [N, 2] on the ground from person boxes [N, 4] (feet [N]: the landmark model saw
    the feet), which boxes place one [N] and which of those from the head [N].
    From the feet: the box bottom's centre back-projected, pushed back half a body depth. From the
    head instead where the box is cut (`cut_boxes`) and the feet point lies more than
    `FEET_FAR_RATIO` times as far as the head point (the top's ray meeting the plane z = size[2]);
    both the ratio and the cut evidence are running medians over `window` boxes, in time order.
    The ratio alone does not tell a person whose legs an occluder hides from a whole one shorter
    than size[2]: a 1.2 m child under a 2.1 m camera gives 2.25."""
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    u = 0.5 * (boxes[:, 0] + boxes[:, 2])
    feet_pt, ok_feet = cam.ground_points(u, boxes[:, 3])
    head, ok_head = cam.head_ground_points(u, boxes[:, 1], size[2])
    dist = np.linalg.norm(feet_pt[:, :2], axis=1)
    horiz = feet_pt[:, :2] / np.maximum(dist, 1e-6)[:, None]
    xy = feet_pt[:, :2] + horiz * size[0] / 2
    d_head = np.linalg.norm(np.nan_to_num(head[:, :2]), axis=1)
    ratio = np.where(ok_head, np.nan_to_num(dist, nan=np.inf) / np.maximum(d_head, 1e-6), 0.0)
    cut = cut_boxes(boxes, feet, cam).astype(float)
    if window > 1:
        ratio = median_filter(ratio, size=window, mode="nearest")
        cut = median_filter(cut, size=window, mode="nearest")
    from_head = ok_head & (~ok_feet | ((ratio > FEET_FAR_RATIO) & (cut > 0.5)))
    if from_head.any():
        xy[from_head] = _head_xy(cam, u[from_head], boxes[from_head], size[2])
    return xy, ok_feet | from_head, from_head


def cut_boxes(boxes: np.ndarray, feet: np.ndarray, cam: Camera) -> np.ndarray:
    """[N] bool: the box may not show a whole person: its feet were not seen, or it lies within
    `BORDER_MARGIN` of its height of the image's left, right or bottom border (the landmark model's
    box of a person cut by the border ends short of it, on feet it guessed)."""
    boxes = np.asarray(boxes, float).reshape(-1, 4)
    m = BORDER_MARGIN * (boxes[:, 3] - boxes[:, 1])
    border = (boxes[:, 0] <= m) | (boxes[:, 2] >= cam.width - m) | (boxes[:, 3] >= cam.height - m)
    return ~np.asarray(feet, bool).reshape(-1) | border


def _head_xy(cam: Camera, u: np.ndarray, boxes: np.ndarray, person: float, rounds: int = 3) -> np.ndarray:
    """Head points [N, 2] of cut boxes [N, 4]: BoxRefiner puts the box top a share of the box's (cut)
    height above the highest face landmark; it is re-placed at that share of the whole person's
    pixel height at the distance found (fy * person / distance), a few rounds."""
    margin = HEAD_TOP / (1.0 + HEAD_TOP + SOLE)  # of the box height
    face = boxes[:, 1] + margin * (boxes[:, 3] - boxes[:, 1])
    top = boxes[:, 1]
    for _ in range(rounds):
        head, ok = cam.head_ground_points(u, top, person)
        dist = np.linalg.norm(head[:, :2], axis=1)
        top = np.where(ok, np.minimum(top, face - margin * cam.fy * person / np.where(ok, dist, 1.0)), top)
    return cam.head_ground_points(u, top, person)[0][:, :2]


def _rate(t: np.ndarray) -> float:
    return 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 30.0


def _odd(n: float) -> int:
    k = max(int(round(n)), 3)
    return k if k % 2 else k + 1
