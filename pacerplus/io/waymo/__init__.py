"""Waymo Open Dataset v2 (Parquet) I/O: schema, streamed reader, writer, range image -> points."""

from pacerplus.io.waymo.range_image import points_from_range_image
from pacerplus.io.waymo.reader import SegmentReader, iter_point_clouds, list_segments
from pacerplus.io.waymo.schema import COMPONENTS, component
from pacerplus.io.waymo.writer import SegmentWriter

__all__ = [
    "COMPONENTS", "SegmentReader", "SegmentWriter", "component", "iter_point_clouds", "list_segments",
    "points_from_range_image",
]
