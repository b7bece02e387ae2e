"""Content splicing: a content item's local joint rotations put on a base motion's chosen joints over its
window, slerp-blended in and out (the blend ramps of `motion.gestures.blend_weight`), and the [T, 24]
mask that tracks those joints there. docs/animate.md, "Content splicing".
"""

from __future__ import annotations

import numpy as np

from pacerplus.animate.spec import Content
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat
from pacerplus.core.rotations import quat_mul, slerp, yaw_of, yaw_quat
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.gestures import GESTURES, Gesture, blend_weight, gesture_side

FPS = 30.0


def window_frames(times: np.ndarray, item: Content) -> np.ndarray:
    """Indices of the frames with start <= t < start + duration (t from the clip's first frame)."""
    return np.flatnonzero((times >= item.start - 1e-9) & (times < item.end - 1e-9))


def source_rotations(item: Content, n: int) -> np.ndarray:
    """[n, 24, 4] the item's local rotations on its window's n frames (30 Hz, from the window start).
    A gesture: its joints on a standing A-pose (a function of time: it goes on as long as the window).
    A file: read at 30 Hz; past its end it loops (`loop`) or holds its last frame."""
    if item.file is None:
        t = np.arange(n) / FPS
        lq = np.tile(a_pose_local_quat(), (n, 1, 1))
        for j, q in GESTURES[item.motion](t, gesture_side(item.motion, item.params), item.params).items():
            lq[:, j] = q
        return lq
    from pacerplus.pipeline.track import read_motion

    clip = read_motion(item.file)
    k = np.arange(n)
    return clip.local_quat[k % clip.num_frames if item.loop else np.minimum(k, clip.num_frames - 1)]


def aligned(src: np.ndarray, base_yaw: float) -> np.ndarray:
    """The source's root rotation turned about z so that its first frame faces `base_yaw` (rad); the
    other joints' rotations are parent-relative and need no turn."""
    out = src.copy()
    turn = yaw_quat(base_yaw - float(yaw_of(src[:1, 0])[0]))
    out[:, 0] = quat_mul(np.broadcast_to(turn, out[:, 0].shape), out[:, 0])
    return out


def splice(base: MotionClip, items: tuple[Content, ...] | list[Content]) -> MotionClip:
    """The base with each item's rotations on its joints inside its window, in order (a later item wins
    where two overlap): weight w(t) ramps 0 -> 1 over `blend` s after the start and back before the end,
    each joint slerps from the base's rotation towards the content's by w. The root path stays the base's."""
    lq = base.local_quat.copy()
    times = base.times - base.t0
    yaw = base.heading()
    for item in items:
        frames = window_frames(times, item)
        if len(frames) == 0:
            continue
        src = aligned(source_rotations(item, len(frames)), float(yaw[frames[0]]))
        w = blend_weight(times[frames], Gesture(item.motion, item.start, item.end, item.blend))
        for j in SKELETON.indices(list(item.joints)):
            lq[frames, j] = slerp(lq[frames, j], src[:, j], w)
    meta = {**base.meta, "animate_content": [{"motion": c.motion, "parts": c.parts, "start": c.start, "duration": c.duration,
                                              "blend": c.blend, "loop": c.loop} for c in items]}
    return MotionClip(base.root_pos.copy(), lq, fps=base.fps, t0=base.t0, meta=meta)


def content_mask(base_mask: np.ndarray, times: np.ndarray, items: tuple[Content, ...] | list[Content]) -> np.ndarray:
    """[T, 24] bool: the base's mask, with each item's joints tracked (1) inside its window."""
    mask = np.array(base_mask, bool)
    for item in items:
        frames = window_frames(times, item)
        mask[np.ix_(frames, SKELETON.indices(list(item.joints)))] = True
    return mask
