"""Waymo Open Dataset v2 (Parquet) I/O: schema, streamed reader, writer, range image -> points."""

from pacerplus.pipeline.waymo.range_image import points_from_range_image
from pacerplus.pipeline.waymo.reader import SegmentReader, iter_point_clouds, list_segments
from pacerplus.pipeline.waymo.schema import COMPONENTS, component
from pacerplus.pipeline.waymo.writer import SegmentWriter

__all__ = [
    "COMPONENTS", "SegmentReader", "SegmentWriter", "component", "iter_point_clouds", "list_segments",
    "points_from_range_image",
]
