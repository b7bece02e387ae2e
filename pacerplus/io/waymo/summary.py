"""A summary of a Waymo v2 log, every component checked on the way (what `pacerplus inspect` prints)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.compute as pc

from pacerplus.core.errors import InputError
from pacerplus.io.waymo.reader import SegmentReader, scan_segments
from pacerplus.io.waymo.schema import (
    CAMERA,
    CAMERA_NAMES,
    COMPONENTS,
    LASER,
    LASER_NAMES,
    LASER_OBJECT,
    TIMESTAMP,
    TYPE_PEDESTRIAN,
)


def check_segment(reader: SegmentReader) -> None:
    """Open every present component (readable Parquet, required columns, one segment name)."""
    for folder in COMPONENTS:
        if reader.has(folder):
            reader.file(folder)


def lidar_points_per_frame(reader: SegmentReader) -> dict[int, list[int]]:
    """Return-1 points (range > 0) per frame for each laser, streamed."""
    spec = COMPONENTS["lidar"]
    values, shape = spec.col("range_image_return1.values"), spec.col("range_image_return1.shape")
    counts: dict[int, list[int]] = {}
    for _, rows in reader.iter_frames("lidar", [LASER, values, shape]):
        for i, laser in enumerate(rows.column(LASER).to_pylist()):
            v = rows.column(values)[i]
            dims = rows.column(shape)[i].as_py()
            n = 0
            if v.is_valid and dims:
                arr = v.values.to_numpy(zero_copy_only=False)
                if arr.size != int(np.prod(dims)):
                    raise InputError(f"{reader.path('lidar')}: frame range image holds {arr.size} values, "
                                     f"shape {dims} needs {int(np.prod(dims))}")
                n = int(np.count_nonzero(arr.reshape(-1, dims[-1])[:, 0] > 0))
            counts.setdefault(int(laser), []).append(n)
    return counts


def summarise_segment(reader: SegmentReader) -> dict[str, Any]:
    check_segment(reader)
    ts = reader.timestamps()
    calib = reader.read("camera_calibration")
    cspec = COMPONENTS["camera_calibration"]
    cameras = [
        {"camera_name": int(n), "name": CAMERA_NAMES.get(int(n), str(n)), "width": int(wd), "height": int(ht)}
        for n, wd, ht in zip(calib.column(CAMERA).to_pylist(), calib.column(cspec.col("width")).to_pylist(),
                             calib.column(cspec.col("height")).to_pylist())
    ]
    image_rows = reader.read("camera_image", [TIMESTAMP, CAMERA])
    per_cam = {c["camera_name"]: 0 for c in cameras}
    for cam in image_rows.column(CAMERA).to_pylist():
        per_cam[int(cam)] = per_cam.get(int(cam), 0) + 1
    for c in cameras:
        c["frames"] = per_cam.get(c["camera_name"], 0)
    counts = lidar_points_per_frame(reader) if reader.has_lidar else {}
    lidar = {LASER_NAMES.get(k, str(k)): {"mean": float(np.mean(v)), "min": int(min(v)), "max": int(max(v))}
             for k, v in sorted(counts.items())}
    bspec = COMPONENTS["lidar_box"]
    boxes = reader.read("lidar_box", [LASER_OBJECT, bspec.col("type")])
    peds = boxes.filter(pc.equal(boxes.column(bspec.col("type")), TYPE_PEDESTRIAN))
    frame_counts: dict[str, int] = {}
    for pid in peds.column(LASER_OBJECT).to_pylist():
        frame_counts[pid] = frame_counts.get(pid, 0) + 1
    with_lidar_kp = set(reader.read_or_empty("lidar_hkp", [LASER_OBJECT]).column(LASER_OBJECT).to_pylist())
    with_camera_kp = _camera_keypoint_pedestrians(reader)
    pedestrians = [
        {"id": pid, "frames": n, "lidar_keypoints": pid in with_lidar_kp, "camera_keypoints": pid in with_camera_kp}
        for pid, n in sorted(frame_counts.items())
    ]
    duration = float((ts[-1] - ts[0]) * 1e-6) if len(ts) else 0.0
    return {
        "segment": reader.segment,
        "frames": int(len(ts)),
        "duration_s": duration,
        "cameras": cameras,
        "lidar_points_per_frame": lidar,
        "pedestrians": pedestrians,
        "has_lidar": reader.has_lidar,
        "pedestrians_with_keypoints": sum(p["lidar_keypoints"] or p["camera_keypoints"] for p in pedestrians),
        "optional_components": {f: reader.has(f) for f, s in COMPONENTS.items() if s.optional},
    }


def _camera_keypoint_pedestrians(reader: SegmentReader) -> set[str]:
    """Laser object ids with camera keypoints (through the association; else camera object ids)."""
    cam_kp = reader.read_or_empty("camera_hkp", ["key.camera_object_id"]).column("key.camera_object_id").to_pylist()
    if not reader.has("camera_to_lidar_box_association"):
        return set(cam_kp)
    assoc = reader.read("camera_to_lidar_box_association", ["key.camera_object_id", LASER_OBJECT])
    mapping = dict(zip(assoc.column("key.camera_object_id").to_pylist(), assoc.column(LASER_OBJECT).to_pylist()))
    return {mapping.get(c, c) for c in cam_kp}


def summarise_log(root: str | Path) -> tuple[list[dict[str, Any]], dict[str, str]]:
    """Summaries of the log's complete segments, and why each other segment is left out."""
    segments, problems = scan_segments(root)
    return [summarise_segment(SegmentReader(root, s)) for s in segments], problems


def format_summary(summary: dict[str, Any]) -> str:
    lines = [
        f"segment   {summary['segment']}",
        f"frames    {summary['frames']}  ({summary['duration_s']:.1f} s)",
        "cameras   " + ", ".join(f"{c['name']} {c['width']}x{c['height']} ({c['frames']} frames)"
                                 for c in summary["cameras"]),
        "lidar     " + (", ".join(f"{k}: {v['mean']:.0f} points/frame (min {v['min']}, max {v['max']})"
                                  for k, v in summary["lidar_points_per_frame"].items())
                          if summary["has_lidar"] else "none (no LiDAR in this log: terrain falls back to flat ground)"),
        f"pedestrians {len(summary['pedestrians'])} tracks, {summary['pedestrians_with_keypoints']} with keypoint labels",
    ]
    for p in summary["pedestrians"]:
        kp = [k for k, flag in (("lidar", p["lidar_keypoints"]), ("camera", p["camera_keypoints"])) if flag]
        lines.append(f"  {p['id']:<24} {p['frames']:>4} frames   keypoints: {', '.join(kp) or '-'}")
    absent = [f for f, has in summary["optional_components"].items() if not has]
    if absent:
        lines.append("absent (optional): " + ", ".join(absent))
    return "\n".join(lines)
