"""Read a Waymo v2 log (``<root>/<component>/<segment>.parquet``), checked and streamed.

`list_segments(root)` finds the segments; `SegmentReader(root, segment)` opens one. Small
components (calibrations, poses, boxes, keypoints) are read whole with `read`; the heavy ones
(camera_image, lidar, lidar_pose) are streamed row group by row group with `iter_frames`, so a
20 s segment never holds all its images. Every problem raises InputError naming the file and the
column or value at fault.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from pacerplus.core.errors import InputError
from pacerplus.core.names import check_name
from pacerplus.io.waymo import range_image as ri
from pacerplus.io.waymo.schema import (
    COMPONENTS,
    LASER,
    REQUIRED_COMPONENTS,
    SEGMENT,
    TIMESTAMP,
    ComponentSpec,
    component,
    types_compatible,
)


def scan_segments(root: str | Path) -> tuple[list[str], dict[str, str]]:
    """The log's complete segments and, per incomplete or unusable one, why it is left out.

    A segment is complete when every required component folder has its file; a segment missing
    one (or whose name cannot name a folder, see `pacerplus.core.names`) is refused alone,
    so one bad segment never blocks the others. Problems of the log as a whole (no folder, a
    missing component folder, no segment at all) raise InputError.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: log folder not found (expected <root>/<component>/<segment>.parquet)")
    found: dict[str, set[str]] = {}
    for folder in REQUIRED_COMPONENTS:
        d = root / folder
        if not d.is_dir():
            raise InputError(f"{d}: component folder '{folder}' missing from the log")
        found[folder] = {p.stem for p in d.glob("*.parquet")}
        if not found[folder]:
            raise InputError(f"{d}: no <segment>.parquet file in component folder '{folder}'")
    names = sorted(set().union(*found.values()))
    problems: dict[str, str] = {}
    for seg in names:
        missing = [f for f in REQUIRED_COMPONENTS if seg not in found[f]]
        if missing:
            problems[seg] = (f"{root / missing[0] / (seg + '.parquet')}: component '{missing[0]}' has no file for "
                             f"segment '{seg}' (segment names differ between components)")
            continue
        try:
            check_name(seg, "segment")
        except InputError as exc:
            problems[seg] = f"{root}: {exc}"
    for folder in LIDAR_COMPONENTS:  # optional (a segment without is camera-only), but no stray segment names
        for stray in sorted((root / folder).glob("*.parquet")):
            if stray.stem not in names:
                problems[stray.stem] = (f"{stray}: component '{folder}' has a file for segment '{stray.stem}', which "
                                        f"the required components do not have (segment names differ between components)")
    segments = [s for s in names if s not in problems]
    if not segments:
        raise InputError(next(iter(problems.values())))
    return segments, problems


def list_segments(root: str | Path) -> list[str]:
    """The log's complete segments (see `scan_segments`; incomplete ones are left out)."""
    return scan_segments(root)[0]


LIDAR_COMPONENTS = ("lidar", "lidar_calibration")


def component_path(root: str | Path, segment: str, folder: str) -> Path:
    """A component's file of a segment in a Waymo v2 log: <root>/<folder>/<segment>.parquet."""
    return Path(root) / folder / f"{segment}.parquet"


class SegmentReader:
    """One segment of a log; opening checks that every required component file exists."""

    def __init__(self, root: str | Path, segment: str) -> None:
        self.root = Path(root)
        self.segment = segment
        self._files: dict[str, pq.ParquetFile] = {}
        if not self.root.is_dir():
            raise InputError(f"{self.root}: log folder not found")
        for folder in REQUIRED_COMPONENTS:
            if not self.path(folder).exists():
                raise InputError(f"{self.path(folder)}: required component '{folder}' missing for segment '{segment}'")
        if self.has("lidar") and not self.has("lidar_calibration"):
            raise InputError(f"{self.path('lidar_calibration')}: component 'lidar_calibration' missing for segment "
                             f"'{segment}' (needed to decode its 'lidar' range images)")

    def path(self, folder: str) -> Path:
        return component_path(self.root, self.segment, folder)

    def has(self, folder: str) -> bool:
        return self.path(folder).exists()

    @property
    def has_lidar(self) -> bool:
        """Whether the segment has a `lidar` component (a camera-only export has none)."""
        return self.has("lidar")

    def file(self, folder: str) -> pq.ParquetFile:
        """The opened Parquet file of a component, with its columns and segment name checked."""
        if folder in self._files:
            return self._files[folder]
        spec = component(folder)
        path = self.path(folder)
        if not path.exists():
            raise InputError(f"{path}: component '{folder}' missing for segment '{self.segment}'")
        try:
            pf = pq.ParquetFile(path)
        except (pa.ArrowInvalid, OSError) as exc:
            raise InputError(f"{path}: not a readable Parquet file (truncated or not Parquet): {exc}") from exc
        check_columns(spec, pf.schema_arrow, path)
        self._check_segment_name(pf, path)
        self._files[folder] = pf
        return pf

    def _check_segment_name(self, pf: pq.ParquetFile, path: Path) -> None:
        try:
            names = pc.unique(pf.read(columns=[SEGMENT]).column(SEGMENT).combine_chunks()).to_pylist()
        except (pa.ArrowInvalid, OSError) as exc:
            raise InputError(f"{path}: not a readable Parquet file (truncated or corrupt data): {exc}") from exc
        bad = sorted(str(n) for n in names if n != self.segment)
        if bad:
            raise InputError(
                f"{path}: {SEGMENT} is '{bad[0]}', expected '{self.segment}' (the segment named by the file)"
            )

    def num_rows(self, folder: str) -> int:
        return self.file(folder).metadata.num_rows

    def read(self, folder: str, columns: list[str] | None = None) -> pa.Table:
        """A whole component (for the small ones), with the official column types."""
        pf = self.file(folder)
        try:
            table = pf.read(columns=columns)
        except (pa.ArrowInvalid, OSError) as exc:
            raise InputError(f"{self.path(folder)}: not a readable Parquet file (corrupt data): {exc}") from exc
        return normalise(component(folder), table, fill_missing=columns is None)

    def read_or_empty(self, folder: str, columns: list[str] | None = None) -> pa.Table:
        """`read` for an optional component; a table with no rows when the log has none."""
        if self.has(folder):
            return self.read(folder, columns)
        schema = component(folder).schema
        return schema.empty_table() if columns is None else pa.schema([schema.field(c) for c in columns]).empty_table()

    def iter_row_groups(self, folder: str, columns: list[str] | None = None) -> Iterator[pa.Table]:
        pf = self.file(folder)
        for i in range(pf.num_row_groups):
            try:
                table = pf.read_row_group(i, columns=columns)
            except (pa.ArrowInvalid, OSError) as exc:
                raise InputError(f"{self.path(folder)}: row group {i} unreadable (corrupt data): {exc}") from exc
            yield normalise(component(folder), table, fill_missing=columns is None)

    def iter_frames(self, folder: str, columns: list[str] | None = None) -> Iterator[tuple[int, pa.Table]]:
        """(timestamp_micros, rows of that frame) in file order, one row group in memory at a time.

        Rows of one frame must be consecutive in the file (the writer and Waymo's files do that).
        """
        if columns is not None and TIMESTAMP not in columns:
            columns = [TIMESTAMP, *columns]
        pending: pa.Table | None = None
        for group in self.iter_row_groups(folder, columns):
            ts = group.column(TIMESTAMP).to_numpy()
            if pending is not None:
                group = pa.concat_tables([pending, group])
                ts = group.column(TIMESTAMP).to_numpy()
            cuts = np.flatnonzero(np.diff(ts)) + 1
            starts = np.concatenate([[0], cuts])
            ends = np.concatenate([cuts, [len(ts)]])
            for a, b in zip(starts[:-1], ends[:-1]):
                yield int(ts[a]), group.slice(a, b - a)
            pending = group.slice(starts[-1], ends[-1] - starts[-1]) if len(ts) else None
        if pending is not None and pending.num_rows:
            yield int(pending.column(TIMESTAMP)[0].as_py()), pending

    def timestamps(self) -> np.ndarray:
        """Frame timestamps (micros, sorted) from vehicle_pose."""
        return np.sort(self.read("vehicle_pose", [TIMESTAMP]).column(TIMESTAMP).to_numpy())


def check_columns(spec: ComponentSpec, schema: pa.Schema, path: Path) -> None:
    names = set(schema.names)
    for col in spec.columns:
        if col.name not in names:
            if col.required:
                raise InputError(f"{path}: missing required column '{col.name}' of component '{spec.folder}'")
            continue
        found = schema.field(col.name).type
        if not types_compatible(found, col.type):
            raise InputError(f"{path}: column '{col.name}' has type {found}, expected {col.type}")


def normalise(spec: ComponentSpec, table: pa.Table, fill_missing: bool = False) -> pa.Table:
    """Cast compatible variants (dictionary strings, plain lists) to the official types; with
    `fill_missing`, add absent optional columns as nulls so every column is there."""
    out_fields, out_cols = [], []
    for col in spec.columns:
        if col.name in table.column_names:
            data = table.column(col.name)
            if data.type != col.type:
                data = data.cast(col.type)
        elif fill_missing:
            data = pa.chunked_array([pa.nulls(table.num_rows, col.type)])
        else:
            continue
        out_fields.append(pa.field(col.name, col.type))
        out_cols.append(data)
    extra = [n for n in table.column_names if n not in {c.name for c in spec.columns}]
    for n in extra:
        out_fields.append(table.schema.field(n))
        out_cols.append(table.column(n))
    return pa.Table.from_arrays(out_cols, schema=pa.schema(out_fields)) if out_cols else table


# ---- decoded values ------------------------------------------------------------------------------

def transforms(table: pa.Table, column: str) -> np.ndarray:
    """[N, 4, 4] from a flattened-transform column."""
    flat = table.column(column).combine_chunks()
    if flat.null_count:
        raise InputError(f"column '{column}' has {flat.null_count} null transform(s)")
    return np.asarray(flat.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, 4, 4)


def range_image_at(table: pa.Table, row: int, prefix: str) -> np.ndarray | None:
    """The [H, W, C] range image of one row (None when that return is absent)."""
    values = table.column(f"{prefix}.values")[row]
    shape = table.column(f"{prefix}.shape")[row]
    if not values.is_valid or not shape.is_valid:
        return None
    dims = [int(x) for x in shape.as_py()]
    arr = values.values.to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
    if arr.size != int(np.prod(dims)):
        raise InputError(f"'{prefix}.values' holds {arr.size} values, shape {dims} needs {int(np.prod(dims))}")
    return arr.reshape(dims)


class LidarCalibration:
    """Extrinsic and beam inclinations of each laser of a segment."""

    def __init__(self, reader: SegmentReader) -> None:
        spec = COMPONENTS["lidar_calibration"]
        table = reader.read("lidar_calibration")
        self.path = reader.path("lidar_calibration")
        ext = transforms(table, spec.col("extrinsic.transform"))
        names = table.column(LASER).to_pylist()
        mins = table.column(spec.col("beam_inclination.min")).to_pylist()
        maxs = table.column(spec.col("beam_inclination.max")).to_pylist()
        vals_col = spec.col("beam_inclination.values")
        vals = table.column(vals_col).to_pylist() if vals_col in table.column_names else [None] * len(names)
        self.extrinsic = {int(n): ext[i] for i, n in enumerate(names)}
        self._incl = {int(n): (mins[i], maxs[i], vals[i]) for i, n in enumerate(names)}

    @property
    def lasers(self) -> list[int]:
        return sorted(self.extrinsic)

    def inclinations(self, laser: int, height: int) -> np.ndarray:
        if laser not in self._incl:
            raise InputError(f"{self.path}: no calibration for laser {laser}")
        lo, hi, values = self._incl[laser]
        try:
            return ri.beam_inclinations(height, lo, hi, None if values is None else np.asarray(values))
        except ValueError as exc:
            raise InputError(f"{self.path}: laser {laser}: {exc}") from exc

    def raw(self, laser: int) -> tuple[float, float, list[float] | None]:
        return self._incl[laser]


def iter_point_clouds(
    reader: SegmentReader, lasers: list[int] | None = None, world: bool = False, return_index: int = 1
) -> Iterator[tuple[int, dict[int, np.ndarray]]]:
    """(timestamp_micros, {laser_name: points [N, 3]}) per frame, streamed.

    Points are in the frame's vehicle frame, or in the world frame with ``world=True`` (using
    vehicle_pose). Per-pixel poses (lidar_pose) are applied when that component is present.
    """
    calib = LidarCalibration(reader)
    poses = None
    if world or reader.has("lidar_pose"):
        vp = reader.read("vehicle_pose")
        poses = dict(zip(vp.column(TIMESTAMP).to_pylist(),
                         transforms(vp, COMPONENTS["vehicle_pose"].col("world_from_vehicle.transform"))))
    pixel_poses = _pixel_pose_frames(reader) if reader.has("lidar_pose") else None
    prefix = f"range_image_return{return_index}"
    spec = COMPONENTS["lidar"]
    cols = [LASER, spec.col(f"{prefix}.values"), spec.col(f"{prefix}.shape")]
    lidar_pose_rows = next(pixel_poses) if pixel_poses is not None else None
    for ts, rows in reader.iter_frames("lidar", cols):
        while pixel_poses is not None and 0 <= lidar_pose_rows[0] < ts:
            lidar_pose_rows = next(pixel_poses)
        clouds: dict[int, np.ndarray] = {}
        for i, laser in enumerate(rows.column(LASER).to_pylist()):
            if lasers is not None and laser not in lasers:
                continue
            image = range_image_at(rows, i, spec.col(prefix))
            if image is None:
                clouds[laser] = np.zeros((0, 3))
                continue
            pixel_pose = None
            frame_pose = poses.get(ts) if poses is not None else None
            if lidar_pose_rows is not None and lidar_pose_rows[0] == ts and laser in lidar_pose_rows[1]:
                pixel_pose = lidar_pose_rows[1][laser]
                if frame_pose is None:
                    raise InputError(f"{reader.path('vehicle_pose')}: no pose for frame {ts}")
            if laser not in calib.extrinsic:
                raise InputError(f"{reader.path('lidar_calibration')}: no calibration for laser {laser}")
            pts = ri.points_from_range_image(
                image, calib.extrinsic[laser], calib.inclinations(laser, image.shape[0]), pixel_pose, frame_pose
            )
            if world:
                if frame_pose is None:
                    raise InputError(f"{reader.path('vehicle_pose')}: no pose for frame {ts}")
                pts = pts @ frame_pose[:3, :3].T + frame_pose[:3, 3]
            clouds[laser] = pts
        yield ts, clouds


def _pixel_pose_frames(reader: SegmentReader) -> Iterator[tuple[int, dict[int, np.ndarray]]]:
    spec = COMPONENTS["lidar_pose"]
    prefix = spec.col("range_image_return1")
    for ts, rows in reader.iter_frames("lidar_pose", [LASER, f"{prefix}.values", f"{prefix}.shape"]):
        out = {}
        for i, laser in enumerate(rows.column(LASER).to_pylist()):
            img = range_image_at(rows, i, prefix)
            if img is not None:
                out[laser] = img
        yield ts, out
    while True:
        yield -1, {}
