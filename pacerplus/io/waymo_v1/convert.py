"""Convert Waymo v1 TFRecord segments to the v2 Parquet layout, streamed record by record.

`convert_file(path, out_root)` reads one .tfrecord (one segment) a record at a time and writes
``out_root/<component>/<segment>.parquet`` through `SegmentWriter`, in row groups of a few frames
(images, range images) or `LABEL_ROWS_PER_GROUP` rows (labels): memory stays flat in the
segment's length. A file that turns out bad leaves nothing new behind (the writer's temporary
files are removed, no component file is renamed into place, an earlier conversion stays whole).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pacerplus.core.errors import InputError
from pacerplus.core.names import check_name
from pacerplus.io.waymo.schema import COMPONENTS, REQUIRED_COMPONENTS
from pacerplus.io.waymo.writer import ROWS_PER_GROUP, SegmentWriter
from pacerplus.io.waymo_v1.decode import SegmentDecoder, parse_frame
from pacerplus.io.waymo_v1.tfrecord import iter_records

# Rows per Parquet row group for the small per-frame components (boxes, keypoints, poses).
LABEL_ROWS_PER_GROUP = 5000


@dataclass(frozen=True)
class Converted:
    """One converted segment and what it cost."""

    source: Path
    segment: str
    frames: int
    bytes_read: int
    seconds: float

    def line(self) -> str:
        mb = self.bytes_read / 1e6
        rate = f"{mb / self.seconds:.1f} MB/s, {self.frames / self.seconds:.1f} frames/s" if self.seconds > 0 else "-"
        return f"{self.segment}: {self.frames} frames, {mb:.1f} MB of {self.source.name} in {self.seconds:.1f} s ({rate})"


def segment_of(path: str | Path) -> str:
    """The segment name of a v1 file (its first frame's context.name), reading one record."""
    path = Path(path)
    for offset, data in iter_records(path):
        return parse_frame(data, f"{path}: record 0 at byte offset {offset}").context.name
    raise InputError(f"{path}: empty TFRecord file (no record)")


def segment_files(out_root: str | Path, segment: str) -> list[Path]:
    """The component files of a segment under a v2 root that exist."""
    return [p for f in COMPONENTS if (p := Path(out_root) / f / f"{segment}.parquet").exists()]


def convert_file(path: str | Path, out_root: str | Path,
                 on_frame: Callable[[int], None] | None = None) -> Converted:
    """Convert one v1 file; replaces the segment's files under `out_root` (others are left alone)."""
    path = Path(path)
    start = time.perf_counter()
    rows = {**ROWS_PER_GROUP, **{f: LABEL_ROWS_PER_GROUP for f in COMPONENTS if f not in ROWS_PER_GROUP}}
    decoder = SegmentDecoder(str(path))
    writer: SegmentWriter | None = None
    frames = 0
    end = 0
    try:
        for offset, data in iter_records(path):
            where = f"{path}: record {frames} at byte offset {offset}"
            frame = parse_frame(data, where)
            if writer is None:
                context = decoder.context_rows(frame, where)
                check_name(decoder.segment, "segment")
                writer = SegmentWriter(out_root, decoder.segment, rows_per_group=rows)
                for folder in REQUIRED_COMPONENTS:  # optional ones are written when the file has their data
                    writer.declare(folder)
                for folder, row in context:
                    writer.add(folder, row)
            for folder, row in decoder.frame_rows(frame, where):
                writer.add(folder, row)
            frames += 1
            end = offset + len(data) + 16
            if on_frame is not None:
                on_frame(frames)
        if writer is None:
            raise InputError(f"{path}: empty TFRecord file (no record)")
        written = set(writer.close())
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    for old in segment_files(out_root, decoder.segment):  # e.g. the lidar_pose of an earlier conversion
        if old not in written:
            old.unlink()
    return Converted(path, decoder.segment, frames, end, time.perf_counter() - start)


def convert(inputs: list[Path], out_root: str | Path,
            on_segment: Callable[[Converted], None] | None = None) -> list[Converted]:
    """Convert v1 files (one segment each) into one v2 log; two files of one segment are refused up front."""
    out_root = Path(out_root)
    check_distinct(inputs)
    os.makedirs(out_root, exist_ok=True)
    done = []
    for path in inputs:
        result = convert_file(path, out_root)
        done.append(result)
        if on_segment is not None:
            on_segment(result)
    return done


def check_distinct(inputs: list[Path]) -> dict[Path, str]:
    """Each file's segment name; InputError when two files hold the same segment."""
    seen: dict[str, Path] = {}
    names = {}
    for path in inputs:
        seg = segment_of(path)
        if seg in seen:
            raise InputError(f"{path}: segment '{seg}' is also in {seen[seg]} (one file per segment)")
        seen[seg] = path
        names[path] = seg
    return names
