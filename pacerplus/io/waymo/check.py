"""`pacerplus inspect --check`: the values `run` relies on, counted per problem and segment.

Errors are damage the run has to skip or fail on (images that do not decode cleanly or are not
the calibrated size, non-finite boxes, duplicate frame timestamps, two boxes of one pedestrian in
a frame); warnings are values the run drops or reorders on its own (implausible boxes by the
ingest config's limits, label rows at no frame, timestamps out of order in the file). Images are
streamed one row group at a time (memory stays flat with the log's size).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pyarrow.compute as pc

from pacerplus.io.waymo.images import decode_checked
from pacerplus.io.waymo.plausibility import BoxLimits, row_problems, speed_outliers
from pacerplus.io.waymo.reader import SegmentReader, transforms
from pacerplus.io.waymo.schema import CAMERA, CAMERA_NAMES, COMPONENTS, LASER_OBJECT, TIMESTAMP, TYPE_PEDESTRIAN

ERROR, WARNING = "error", "warning"
IMAGE_COLUMN = COMPONENTS["camera_image"].col("image")
LABELS = ("camera_box", "camera_hkp", "lidar_hkp")  # besides lidar_box


@dataclass
class Problem:
    level: str  # error | warning
    component: str
    kind: str
    count: int
    first: str  # where the first one is, and what it is

    def line(self) -> str:
        return f"{self.level:<7} {self.component} {self.kind}: {self.count} (first: {self.first})"


class _Tally:
    """Problems by (level, component, kind), keeping the first example of each."""

    def __init__(self) -> None:
        self.found: dict[tuple[str, str, str], Problem] = {}

    def add(self, level: str, component: str, kind: str, first: str, count: int = 1) -> None:
        if count <= 0:
            return
        key = (level, component, kind)
        if key in self.found:
            self.found[key].count += count
        else:
            self.found[key] = Problem(level, component, kind, count, first)

    def problems(self) -> list[Problem]:
        return sorted(self.found.values(), key=lambda p: (p.level != ERROR, p.component, p.kind))


def _frames(reader: SegmentReader, tally: _Tally) -> tuple[np.ndarray, dict[int, np.ndarray]]:
    """The frame timestamps (sorted, unique) and world_from_vehicle per timestamp."""
    table = reader.read("vehicle_pose")
    ts = table.column(TIMESTAMP).to_numpy()
    steps = np.diff(ts)
    if (steps == 0).any():
        tally.add(ERROR, "vehicle_pose", "duplicate_timestamps", f"{TIMESTAMP} {int(ts[1:][steps == 0][0])}",
                  int((steps == 0).sum()))
    if (steps < 0).any():
        tally.add(WARNING, "vehicle_pose", "timestamps_out_of_order", f"{TIMESTAMP} {int(ts[1:][steps < 0][0])}",
                  int((steps < 0).sum()))
    poses = transforms(table, COMPONENTS["vehicle_pose"].col("world_from_vehicle.transform"))
    bad = ~np.isfinite(poses.reshape(len(ts), -1)).all(axis=1)
    if bad.any():
        tally.add(ERROR, "vehicle_pose", "non_finite_pose", f"{TIMESTAMP} {int(ts[bad][0])}", int(bad.sum()))
    return np.unique(ts), dict(zip(ts.tolist(), poses))


def _images(reader: SegmentReader, frames: np.ndarray, tally: _Tally) -> None:
    spec = COMPONENTS["camera_calibration"]
    calib = reader.read("camera_calibration", [CAMERA, spec.col("width"), spec.col("height")])
    sizes = {int(c): (int(w), int(h)) for c, w, h in zip(*(calib.column(i).to_pylist() for i in range(3)))}
    last: dict[int, int] = {}
    for group in reader.iter_row_groups("camera_image", [TIMESTAMP, CAMERA, IMAGE_COLUMN]):
        stamps, cams = group.column(TIMESTAMP).to_numpy(), group.column(CAMERA).to_numpy()
        images = group.column(IMAGE_COLUMN)
        for r, (ts, cam) in enumerate(zip(stamps.tolist(), cams.tolist())):
            where = f"{TIMESTAMP} {ts}, camera {CAMERA_NAMES.get(cam, cam)}"
            if ts < last.get(cam, ts):
                tally.add(WARNING, "camera_image", "timestamps_out_of_order", where)
            last[cam] = ts
            if not np.isin(ts, frames):
                tally.add(WARNING, "camera_image", "not_a_frame", where)
            if cam not in sizes:
                tally.add(ERROR, "camera_image", "uncalibrated_camera", where)
            decoded = decode_checked(images[r].as_py(), sizes.get(cam))
            if decoded.problem:
                tally.add(ERROR, "camera_image", decoded.problem, f"{where}: {decoded.detail}")
        del group, images


def _boxes(reader: SegmentReader, frames: np.ndarray, poses: dict[int, np.ndarray], limits: BoxLimits,
           tally: _Tally) -> None:
    spec = COMPONENTS["lidar_box"]
    boxes = reader.read("lidar_box")
    boxes = boxes.filter(pc.equal(boxes.column(spec.col("type")), TYPE_PEDESTRIAN))
    ids = np.array(boxes.column(LASER_OBJECT).to_pylist(), dtype=object).astype(str)
    ts = boxes.column(TIMESTAMP).to_numpy()
    num = lambda p: np.asarray(pc.fill_null(boxes.column(spec.col(p)), np.nan).to_numpy(), float)  # noqa: E731
    centre = np.column_stack([num(f"box.center.{a}") for a in "xyz"])
    size = np.column_stack([num(f"box.size.{a}") for a in "xyz"])
    problems = row_problems(centre, size, num("box.heading"), limits)
    in_frames = np.isin(ts, frames)
    where = lambda i: f"pedestrian {ids[i]}, {TIMESTAMP} {int(ts[i])}"  # noqa: E731
    for i in np.flatnonzero(~in_frames):
        tally.add(WARNING, "lidar_box", "not_a_frame", where(i))
    pairs: dict[tuple[str, int], int] = {}
    for i in range(len(ids)):
        key = (ids[i], int(ts[i]))
        if key in pairs:
            tally.add(ERROR, "lidar_box", "two_boxes_in_a_frame", where(i))
        pairs[key] = i
    for pid in np.unique(ids):
        sel = np.flatnonzero((ids == pid) & (problems == "") & in_frames)
        sel = sel[np.argsort(ts[sel], kind="stable")]
        m = np.stack([poses[int(t)] for t in ts[sel]]) if len(sel) else np.zeros((0, 4, 4))
        world = np.einsum("nij,nj->ni", m[:, :3, :3], centre[sel]) + m[:, :3, 3]  # the ego moves
        problems[sel[speed_outliers(ts[sel] / 1e6, world, limits.max_speed)]] = "speed"
    for i in np.flatnonzero(problems != ""):
        level = ERROR if problems[i] == "non_finite" else WARNING
        tally.add(level, "lidar_box", f"implausible_{problems[i]}" if level == WARNING else "non_finite", where(i))


def _labels(reader: SegmentReader, frames: np.ndarray, tally: _Tally) -> None:
    for folder in LABELS:
        if not reader.has(folder):
            continue
        ts = reader.read(folder, [TIMESTAMP]).column(TIMESTAMP).to_numpy()
        bad = ~np.isin(ts, frames)
        if bad.any():
            tally.add(WARNING, folder, "not_a_frame", f"{TIMESTAMP} {int(ts[bad][0])}", int(bad.sum()))


def check_values(reader: SegmentReader, limits: BoxLimits) -> list[Problem]:
    """Every problem found in the segment's values, errors first."""
    tally = _Tally()
    frames, poses = _frames(reader, tally)
    _images(reader, frames, tally)
    _boxes(reader, frames, poses, limits, tally)
    _labels(reader, frames, tally)
    return tally.problems()


def as_json(problems: list[Problem]) -> list[dict[str, Any]]:
    return [asdict(p) for p in problems]


def format_check(segment: str, problems: list[Problem]) -> str:
    """'check     3 errors, 1 warning' and one indented line per problem (or 'check     ok')."""
    n_err = sum(p.level == ERROR for p in problems)
    n_warn = len(problems) - n_err
    if not problems:
        return "check     ok (images decode at the calibrated size, boxes finite and plausible, timestamps in order)"
    head = f"check     {n_err} error kind(s), {n_warn} warning kind(s) in segment {segment}"
    return "\n".join([head, *(f"  {p.line()}" for p in problems)])
