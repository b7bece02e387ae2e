"""Score an imported log against the truth of its synthetic video (pacerplus.video.synthetic).

Per frame, truth boxes of visible pedestrians are matched to the log's camera boxes (Hungarian on
IoU >= `MIN_IOU`); tracked = matched share of visible (pedestrian, frame) pairs; an identity switch
is a pedestrian matched to another track id than at its previous match; the ground error is the
horizontal distance between the log's lidar_box centre and the truth's 3D box centre, binned by the
truth's distance from the camera.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import linear_sum_assignment

from pacerplus.io.waymo.reader import SegmentReader
from pacerplus.io.waymo.schema import COMPONENTS, LASER_OBJECT, TIMESTAMP
from pacerplus.video.anchors import iou
from pacerplus.video.importer import T0_MICROS
from pacerplus.video.source import LOG_HZ
from pacerplus.video.synthetic import VideoTruth

MIN_IOU = 0.3
RANGE_BINS = ((0.0, 10.0), (10.0, 15.0), (15.0, 25.0), (25.0, 60.0))


@dataclass
class Score:
    visible: int = 0
    tracked: int = 0
    switches: int = 0
    errors: list[tuple[float, float]] = field(default_factory=list)  # (truth range m, ground error m)

    def add(self, other: "Score") -> None:
        self.visible += other.visible
        self.tracked += other.tracked
        self.switches += other.switches
        self.errors += other.errors

    def error_at(self, lo: float, hi: float) -> tuple[float, float, int]:
        """(median, mean) ground error and count of matches with the truth's range in [lo, hi)."""
        e = np.array([err for r, err in self.errors if lo <= r < hi])
        return (float(np.median(e)), float(e.mean()), len(e)) if len(e) else (float("nan"), float("nan"), 0)


def _frame_index(ts: np.ndarray) -> np.ndarray:
    return np.round((ts - T0_MICROS) * 1e-6 * LOG_HZ).astype(int)


def score_log(log: Path, segment: str, truth: VideoTruth) -> Score:
    r = SegmentReader(log, segment)
    cb = r.read("camera_box")
    spec = COMPONENTS["camera_box"]
    cf = _frame_index(cb.column(TIMESTAMP).to_numpy())
    obj = np.array(cb.column("key.camera_object_id").to_pylist())
    cx, cy = cb.column(spec.col("box.center.x")).to_numpy(), cb.column(spec.col("box.center.y")).to_numpy()
    sx, sy = cb.column(spec.col("box.size.x")).to_numpy(), cb.column(spec.col("box.size.y")).to_numpy()
    boxes = np.stack([cx - sx / 2, cy - sy / 2, cx + sx / 2, cy + sy / 2], axis=1)
    lb = r.read("lidar_box")
    ls = COMPONENTS["lidar_box"]
    lf = _frame_index(lb.column(TIMESTAMP).to_numpy())
    lid = np.array(lb.column(LASER_OBJECT).to_pylist())
    lxy = np.stack([lb.column(ls.col("box.center.x")).to_numpy(), lb.column(ls.col("box.center.y")).to_numpy()], 1)
    centre = {(int(f), str(i)): xy for f, i, xy in zip(lf, lid, lxy)}
    out = Score()
    last = [None] * len(truth.ped_ids)
    vis = truth.visible
    for k in range(len(truth.times)):
        peds = np.flatnonzero(vis[:, k])
        out.visible += len(peds)
        mine = np.flatnonzero(cf == k)
        if not len(peds) or not len(mine):
            continue
        ov = iou(truth.box[peds, k], boxes[mine])
        rows, cols = linear_sum_assignment(-ov)
        for a, b in zip(rows, cols):
            if ov[a, b] < MIN_IOU:
                continue
            p, track = int(peds[a]), obj[mine[b]].split("-")[0]
            out.tracked += 1
            if last[p] is not None and last[p] != track:
                out.switches += 1
            last[p] = track
            est = centre.get((k, track))
            if est is not None:
                t = truth.centre[p, k]
                out.errors.append((float(np.hypot(t[0], t[1])), float(np.hypot(*(est - t[:2])))))
    return out
