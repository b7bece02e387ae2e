"""The LiDAR returns on each pedestrian: per frame, the points inside its 3D box (grown by a margin).

The terrain stage decodes every sweep already; `PedestrianPoints.watch` taps that stream, keeps
the returns inside each pedestrian's box of the sweep's frame (ingest's TRACKS, world frame minus
the origin shift), and `write` stores them as PEDESTRIAN_POINTS for pose3d's LiDAR term.
Returns closer than `ground_clearance` above the box bottom are left out: they are the ground
under the feet as often as the soles.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pacerplus.core.artefacts import read_parquet, write_npz
from pacerplus.core.catalogue import PEDESTRIAN_POINTS, TRACKS
from pacerplus.core.config import validate
from pacerplus.core.stage import StageContext
from pacerplus.stages.terrain.accumulate import LidarSweep

LOG = logging.getLogger(__name__)
BOX_COLUMNS = ["laser_object_id", "frame_index", "timestamp_micros", "center_x", "center_y", "center_z",
               "length", "width", "height", "heading"]


@dataclass(frozen=True)
class PedestrianBoxes:
    """Every kept pedestrian's 3D box per frame, keyed by timestamp."""

    ids: list[str]  # pedestrian ids, the order of the artefact's `pedestrian` index
    by_time: dict[int, list[tuple[int, int, np.ndarray]]]  # ts -> [(ped index, frame_index, box [7])]

    @classmethod
    def from_tracks(cls, table: Any, ids: list[str]) -> "PedestrianBoxes":
        cols = {c: table.column(c).to_numpy(zero_copy_only=False) for c in BOX_COLUMNS}
        index = {p: k for k, p in enumerate(ids)}
        by_time: dict[int, list[tuple[int, int, np.ndarray]]] = {}
        for r in range(len(cols["frame_index"])):
            k = index.get(str(cols["laser_object_id"][r]))
            box = np.array([cols[c][r] for c in BOX_COLUMNS[3:]], float)
            if k is None or not np.isfinite(box).all():
                continue
            by_time.setdefault(int(cols["timestamp_micros"][r]), []).append((k, int(cols["frame_index"][r]), box))
        return cls(list(ids), by_time)


def points_in_box(points: np.ndarray, box: np.ndarray, margin: float, ground_clearance: float) -> np.ndarray:
    """[N] bool: inside the box (centre xyz, length, width, height, heading) grown by `margin` on
    every side, and at least `ground_clearance` above its (ungrown) bottom."""
    c, (length, width, height), yaw = box[:3], box[3:6], box[6]
    half = np.array([length, width, height]) / 2 + margin
    d = points - c
    near = np.flatnonzero((np.abs(d[:, :2]) <= np.hypot(half[0], half[1])).all(1) & (np.abs(d[:, 2]) <= half[2]))
    if near.size == 0:
        return np.zeros(len(points), bool)
    cs, sn = np.cos(yaw), np.sin(yaw)
    x = cs * d[near, 0] + sn * d[near, 1]
    y = -sn * d[near, 0] + cs * d[near, 1]
    hit = (np.abs(x) <= half[0]) & (np.abs(y) <= half[1]) & (d[near, 2] >= -height / 2 + ground_clearance)
    out = np.zeros(len(points), bool)
    out[near[hit]] = True
    return out


@dataclass
class PedestrianPoints:
    """Collects the returns on each pedestrian from a stream of sweeps (`watch`)."""

    boxes: PedestrianBoxes
    margin: float
    ground_clearance: float
    parts: list[tuple[int, int, int, np.ndarray]] = field(default_factory=list)  # (ped, frame, ts, xyz [n,3])
    seconds: float = 0.0  # CPU time spent selecting (logged; not in the artefact, which stays byte-reproducible)
    sweeps: int = 0

    def take(self, sweep: LidarSweep) -> None:
        tic = time.process_time()
        self.sweeps += 1
        pts = np.asarray(sweep.points, float)
        for k, fi, box in self.boxes.by_time.get(int(sweep.timestamp_micros), []):
            inside = points_in_box(pts, box, self.margin, self.ground_clearance)
            if inside.any():
                self.parts.append((k, fi, int(sweep.timestamp_micros), pts[inside]))
        self.seconds += time.process_time() - tic

    def watch(self, sweeps: Iterable[LidarSweep]) -> Iterator[LidarSweep]:
        """The same sweeps, each looked at on its way through."""
        for sweep in sweeps:
            self.take(sweep)
            yield sweep

    def arrays(self) -> dict[str, np.ndarray]:
        """pedestrian [N] int16, frame_index [N] int32, timestamp_micros [N] int64, xyz [N,3] float32,
        sorted by pedestrian, then frame."""
        parts = sorted(self.parts, key=lambda p: (p[0], p[1]))
        n = [len(p[3]) for p in parts]
        return {
            "pedestrian": np.repeat([p[0] for p in parts], n).astype(np.int16),
            "frame_index": np.repeat([p[1] for p in parts], n).astype(np.int32),
            "timestamp_micros": np.repeat([p[2] for p in parts], n).astype(np.int64),
            "xyz": (np.concatenate([p[3] for p in parts]) if parts else np.zeros((0, 3))).astype(np.float32),
        }


def collector(ctx: StageContext, ids: list[str], margin: float, ground_clearance: float) -> PedestrianPoints:
    """A collector for the boxes of pedestrians `ids` in ingest's TRACKS."""
    table = read_parquet(ctx.path(TRACKS), BOX_COLUMNS)
    return PedestrianPoints(PedestrianBoxes.from_tracks(table, ids), margin, ground_clearance)


def write(ctx: StageContext, points: PedestrianPoints | None, ids: list[str], origin_shift: list[float],
          provenance: dict[str, Any], world_frame: str, margin: float, ground_clearance: float) -> dict[str, Any]:
    """Write PEDESTRIAN_POINTS (empty arrays without LiDAR: `points` None) and return its summary."""
    arrays = points.arrays() if points is not None else PedestrianPoints(PedestrianBoxes(ids, {}), margin, 0.0).arrays()
    counts = np.bincount(arrays["pedestrian"].astype(int), minlength=len(ids))
    frames = {p: int(len(np.unique(arrays["frame_index"][arrays["pedestrian"] == k]))) for k, p in enumerate(ids)}
    meta = {
        **provenance,
        "segment": ctx.segment,
        "world_frame": world_frame,
        "origin_shift": list(origin_shift),
        "source": "lidar" if points is not None else "none",
        "pedestrians": list(ids),
        "points_per_pedestrian": {p: int(c) for p, c in zip(ids, counts)},
        "frames_per_pedestrian": frames,
        "margin": margin,
        "ground_clearance": ground_clearance,
        "sweeps": points.sweeps if points is not None else 0,
    }
    validate(meta, str(PEDESTRIAN_POINTS.schema), str(ctx.path(PEDESTRIAN_POINTS)))
    write_npz(ctx.path(PEDESTRIAN_POINTS), meta=meta, **arrays)
    LOG.info("pedestrian points %s: %d returns on %d pedestrians, %.3f CPU s to select", ctx.segment,
             len(arrays["xyz"]), len(ids), points.seconds if points is not None else 0.0)
    return {"points": int(len(arrays["xyz"]))}
