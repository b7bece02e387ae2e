"""One line per segment on the damaged input a run skipped (for the run summary): camera frames
skipped for bad images (keypoints.npz `frames_bad_image`), implausible boxes and label rows at no
frame that ingest dropped (segment.json `implausible_boxes`, `rows_not_in_frames`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pacerplus.core.catalogue import KEYPOINTS, SEGMENT, read_segment
from pacerplus.io.waymo.images import IMAGE_PROBLEMS
from pacerplus.io.waymo.plausibility import BOX_PROBLEMS


def _add(total: dict[str, int], counts: dict[str, int]) -> None:
    for k, v in counts.items():
        total[k] = total.get(k, 0) + int(v)


def _fmt(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items() if v)


def _keypoints_meta(path: Path) -> dict:
    """keypoints.npz metadata only (the arrays are not read); {} for an unreadable file."""
    try:
        with np.load(path, allow_pickle=False) as z:
            return json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
    except (OSError, ValueError, EOFError, KeyError):
        return {}


def segment_damage(seg_dir: Path) -> str | None:
    """'<segment>: skipped as damaged: ...' or None when the segment's artefacts record no damage."""
    parts = []
    frames: dict[str, int] = dict.fromkeys(IMAGE_PROBLEMS, 0)
    peds = 0
    for path in sorted((seg_dir / KEYPOINTS.stage).glob(f"*/{KEYPOINTS.name}")):  # every pedestrian's
        bad = _keypoints_meta(path).get("frames_bad_image") or {}
        if sum(bad.values()):
            peds += 1
            _add(frames, bad)
    if sum(frames.values()):
        parts.append(f"{sum(frames.values())} camera frame(s) of {peds} pedestrian(s) ({_fmt(frames)})")
    if SEGMENT.path(seg_dir).exists():
        segment = read_segment(seg_dir)
        boxes: dict[str, int] = dict.fromkeys(BOX_PROBLEMS, 0)
        for counts in (segment.get("implausible_boxes") or {}).values():
            _add(boxes, counts)
        if sum(boxes.values()):
            parts.append(f"{sum(boxes.values())} implausible box(es) ({_fmt(boxes)})")
        rows = segment.get("rows_not_in_frames") or {}
        if sum(rows.values()):
            parts.append(f"{sum(rows.values())} label row(s) at no frame ({_fmt(rows)})")
    return f"{seg_dir.name}: skipped as damaged: " + "; ".join(parts) if parts else None
