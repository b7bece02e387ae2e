"""What the terrain stage reads: ingest's pedestrian tracks and origin shift, and the log's LiDAR.

Adapters from artefacts and the Waymo reader to the plain arrays of `accumulate`:
`PedestrianTracks` (per pedestrian: world xy path and foot heights), and a stream of
`LidarSweep`s (one per LiDAR frame, world frame minus the origin shift, with that frame's
labelled boxes moved to the world frame).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
from scipy.spatial.transform import Rotation

from pacerplus.core.artefacts import read_parquet
from pacerplus.core.catalogue import SEGMENT, TRACKS, read_segment
from pacerplus.core.errors import InputError
from pacerplus.io.waymo.reader import SegmentReader, component_path, iter_point_clouds, transforms
from pacerplus.io.waymo.schema import COMPONENTS, TIMESTAMP
from pacerplus.stages.terrain.accumulate import Boxes, LidarSweep, to_world

TRACK_COLUMNS = ["laser_object_id", "timestamp_micros", "center_x", "center_y", "center_z", "height"]


@dataclass(frozen=True)
class PedestrianTracks:
    """World-frame (origin-shifted) pedestrian paths from ingest's TRACKS."""

    paths: dict[str, np.ndarray]  # id -> [T,2] xy, time order
    foot_z: dict[str, np.ndarray]  # id -> [T] box bottom height
    origin_shift: np.ndarray  # [3] subtracted from Waymo world coordinates
    source: str  # the tracks file, for messages

    def feet_paths(self) -> dict[str, np.ndarray]:
        """id -> [T,3]: path xy with the foot height as third column."""
        return {pid: np.column_stack([xy, self.foot_z[pid]]) for pid, xy in self.paths.items()}


def read_tracks(segment_dir: Path, only: list[str] | None = None) -> PedestrianTracks:
    """Pedestrian paths of a segment from ingest's TRACKS and SEGMENT."""
    segment = read_segment(segment_dir)
    if "origin_shift" not in segment:
        raise InputError(f"{SEGMENT.path(segment_dir)}: field 'origin_shift' missing (expected [x, y, z] in m)")
    path = TRACKS.path(segment_dir)
    table = read_parquet(path)
    missing = [c for c in TRACK_COLUMNS if c not in table.column_names]
    if missing:
        raise InputError(f"{path}: columns {missing} missing (expected ingest's {TRACKS.name})")
    table = table.select(TRACK_COLUMNS)
    ids = np.array(table.column("laser_object_id").to_pylist(), dtype=object)
    col = {c: table.column(c).to_numpy() for c in TRACK_COLUMNS[1:]}
    wanted = set(segment.get("pedestrians", [])) or set(ids.tolist())
    if only:
        wanted &= set(only)
    paths, feet = {}, {}
    for pid in sorted(wanted):
        sel = np.flatnonzero(ids == pid)
        if sel.size == 0:
            continue
        sel = sel[np.argsort(col["timestamp_micros"][sel], kind="stable")]
        xy = np.column_stack([col["center_x"][sel], col["center_y"][sel]])
        z = col["center_z"][sel] - col["height"][sel] / 2
        ok = np.isfinite(xy).all(axis=1) & np.isfinite(z)
        if ok.any():
            paths[str(pid)], feet[str(pid)] = xy[ok], z[ok]
    if not paths:
        raise InputError(f"{path}: no pedestrian track to build the terrain around")
    return PedestrianTracks(paths, feet, np.asarray(segment["origin_shift"], dtype=float), str(path))


def lidar_path(log_dir: Path, segment: str) -> Path:
    return component_path(log_dir, segment, "lidar")


def has_lidar(log_dir: Path, segment: str) -> bool:
    """Whether the log holds LiDAR returns for the segment (a lidar file with at least one row)."""
    path = lidar_path(log_dir, segment)
    if not path.exists():
        return False
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(path).metadata.num_rows > 0
    except (OSError, ValueError) as exc:
        raise InputError(f"{path}: not a readable Parquet file ({exc})") from exc


def vehicle_poses(reader: SegmentReader) -> dict[int, np.ndarray]:
    """timestamp_micros -> world_from_vehicle [4,4] (Waymo world, not shifted)."""
    table = reader.read("vehicle_pose")
    mats = transforms(table, COMPONENTS["vehicle_pose"].col("world_from_vehicle.transform"))
    return dict(zip(table.column(TIMESTAMP).to_pylist(), mats))


def boxes_by_frame(reader: SegmentReader, poses: dict[int, np.ndarray], origin_shift: np.ndarray) -> dict[int, Boxes]:
    """Every labelled LiDAR box (any type) per frame, moved to the shifted world frame."""
    spec = COMPONENTS["lidar_box"]
    names = ["box.center.x", "box.center.y", "box.center.z", "box.size.x", "box.size.y", "box.size.z", "box.heading"]
    table = reader.read("lidar_box", [TIMESTAMP, *[spec.col(n) for n in names]])
    stamps = table.column(TIMESTAMP).to_numpy()
    vals = np.column_stack([np.asarray(pc.fill_null(table.column(spec.col(n)), np.nan).to_numpy(), float) for n in names])
    out: dict[int, Boxes] = {}
    for ts in np.unique(stamps):
        pose = poses.get(int(ts))
        if pose is None:  # a label row at no frame: ingest drops and counts it (rows_not_in_frames)
            continue
        v = vals[stamps == ts]
        v = v[np.isfinite(v).all(axis=1)]
        yaw = Rotation.from_matrix(pose[:3, :3]).as_euler("ZYX")[0]
        out[int(ts)] = Boxes(
            centre=to_world(v[:, :3], pose, origin_shift), size=v[:, 3:6], heading=v[:, 6] + yaw
        )
    return out


def iter_sweeps(log_dir: Path, segment: str, origin_shift: np.ndarray) -> Iterator[LidarSweep]:
    """One LidarSweep per LiDAR frame of the segment (all lasers, first return), streamed."""
    reader = SegmentReader(log_dir, segment)
    poses = vehicle_poses(reader)
    boxes = boxes_by_frame(reader, poses, origin_shift)
    for ts, clouds in iter_point_clouds(reader, world=True):
        pose = poses.get(ts)
        if pose is None:
            raise InputError(f"{reader.path('vehicle_pose')}: no pose for lidar frame {ts}")
        pts = np.concatenate([c for _, c in sorted(clouds.items())]) if clouds else np.zeros((0, 3))
        yield LidarSweep(
            points=pts - origin_shift,
            sensor_xyz=pose[:3, 3] - origin_shift,
            boxes=boxes.get(ts, Boxes.empty()),
            timestamp_micros=int(ts),
        )
