"""Physically implausible pedestrian boxes: what ingest drops (and counts) and `inspect --check` reports.

A box is implausible when a value is not finite (or a size not positive), a side is longer than
a pedestrian can be, it lies farther from the ego vehicle than labels reach, or reaching it from
the track's neighbouring boxes needs a speed no pedestrian has (one box 1 km off, a centre of
1e15 m: these would grow the terrain grid without bound).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Why a box is dropped, in the order messages list them.
BOX_PROBLEMS = ("non_finite", "size", "range", "speed")


@dataclass(frozen=True)
class BoxLimits:
    """The ingest config's plausibility thresholds."""

    max_size: float = 3.0  # m, any side
    max_range: float = 150.0  # m, xy distance of the box centre from the ego vehicle
    max_speed: float = 12.0  # m/s between two boxes of one track


def row_problems(center_vehicle: np.ndarray, size: np.ndarray, heading: np.ndarray, limits: BoxLimits) -> np.ndarray:
    """[N] object array: the first problem of each box on its own ('' = none); centre [N, 3] in
    the vehicle frame, size [N, 3], heading [N]."""
    out = np.full(len(heading), "", dtype=object)
    finite = np.isfinite(np.column_stack([center_vehicle, size, heading])).all(axis=1) & (size > 0).all(axis=1)
    with np.errstate(invalid="ignore", over="ignore"):
        too_big = finite & (size > limits.max_size).any(axis=1)
        too_far = finite & ~too_big & (np.hypot(center_vehicle[:, 0], center_vehicle[:, 1]) > limits.max_range)
    out[~finite] = "non_finite"
    out[too_big] = "size"
    out[too_far] = "range"
    return out


def speed_outliers(t: np.ndarray, center_world: np.ndarray, max_speed: float) -> np.ndarray:
    """[N] bool: boxes of ONE track (time order, finite centres) that no pedestrian could reach.

    Repeatedly drops the box whose both neighbouring steps are too fast (the fastest first);
    then an end box whose one step is too fast while the next step is not; then, where a too-fast
    step remains (two tracks under one id), every piece but the longest (the earliest on ties).
    """
    n = len(t)
    drop = np.zeros(n, bool)
    if n < 2:
        return drop
    while True:
        kept = np.flatnonzero(~drop)
        if len(kept) < 2:
            return drop
        dt = np.diff(t[kept])
        dist = np.linalg.norm(np.diff(center_world[kept], axis=0), axis=1)
        speed = np.where(dt > 0, dist / np.where(dt > 0, dt, 1.0), 0.0)
        fast = speed > max_speed
        if not fast.any():
            return drop
        both = np.flatnonzero(fast[:-1] & fast[1:])  # interior box kept[j + 1]
        if len(both):
            j = both[np.argmax(np.minimum(speed[:-1], speed[1:])[both])]
            drop[kept[j + 1]] = True
            continue
        if len(kept) >= 3 and fast[0] and not fast[1]:
            drop[kept[0]] = True
            continue
        if len(kept) >= 3 and fast[-1] and not fast[-2]:
            drop[kept[-1]] = True
            continue
        cuts = np.concatenate([[0], np.flatnonzero(fast) + 1, [len(kept)]])
        longest = int(np.argmax(np.diff(cuts)))
        for p in range(len(cuts) - 1):
            if p != longest:
                drop[kept[cuts[p]:cuts[p + 1]]] = True
        return drop


def count_problems(problems: np.ndarray) -> dict[str, int]:
    """Every problem of `BOX_PROBLEMS` with its count in `problems` (0 where none)."""
    return {p: int(np.count_nonzero(problems == p)) for p in BOX_PROBLEMS}


def format_counts(counts: dict[str, int]) -> str:
    """'non_finite 1, speed 2' (non-zero counts only), or 'none'."""
    return ", ".join(f"{k} {v}" for k, v in counts.items() if v) or "none"
