"""`import_video`: a plain video -> a Waymo v2 log (one segment) the pipeline runs on unchanged.

One pass over the frames (streamed): each frame the log shows is JPEG-encoded and written at once
(camera_image, vehicle_pose: a still vehicle at the origin); people are detected (a coarse window
scan every `SCAN_EVERY_S`, the fine windows spread over `FINE_SCAN_EVERY_S`, and one window around
each tracked person), their boxes tightened by the
landmark model and tracked. Then the camera's height and pitch (given, or fitted to the people),
and per track the camera_box, lidar_box (estimated on the ground plane) and association rows.
No LiDAR is written: terrain falls back to flat ground. `LOG/video_import/<segment>.json` says
where every value came from (docs/video.md).
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pacerplus import __version__
from pacerplus.core.artefacts import write_json
from pacerplus.core.errors import InputError, UsageError
from pacerplus.io.waymo import writer as ww
from pacerplus.io.waymo.schema import TIMESTAMP, TYPE_PEDESTRIAN
from pacerplus.video import camera as cm
from pacerplus.video.boxes import NOMINAL_SIZE, track_boxes
from pacerplus.video.detector import BoxRefiner, Detections, PersonDetector, ScanSchedule, around, worth_refining
from pacerplus.video.source import LOG_HZ, open_source, tick_window, ticks
from pacerplus.video.tracker import Tracker, TrackerSettings

T0_MICROS = 1_700_000_000_000_000  # the log's first frame (fixed: a rerun writes the same log)
CAMERA_NAME = 1  # Waymo FRONT
DETECT_MAX_SIDE = 1280  # px: frames are downscaled to this long side for detection
SCAN_EVERY_S = 0.5  # s between full-frame scans for new people (coarse windows)
FINE_SCAN_EVERY_S = 1.0  # s to cover the frame once with the fine windows (small, far people)
JPEG_QUALITY = 92
METADATA_DIR = "video_import"
BOX_SOURCE = ("estimated from video (monocular: box bottom back-projected onto flat ground, or the box top at the person height where the bottom is hidden), not measured")


@dataclass(frozen=True)
class ImportOptions:
    fov: float | None = None  # horizontal degrees
    intrinsics: str | None = None  # "fx,fy,cx,cy"
    camera_height: float | None = None  # m
    pitch: float | None = None  # degrees, + = down
    fps: float | None = None  # overrides the container's rate (needed for a frame folder)
    start: float | None = None  # s
    end: float | None = None  # s
    person_height: float = cm.PERSON_HEIGHT
    segment: str | None = None
    threads: int = 1
    tracker: TrackerSettings = field(default_factory=TrackerSettings)


@dataclass(frozen=True)
class ImportResult:
    segment: str
    frames: int  # 30 Hz ticks written
    tracks: int
    camera: cm.Camera
    estimate: cm.MountEstimate | None
    metadata: Path
    seconds: float
    detector_calls: int


def segment_name(video: Path) -> str:
    stem = re.sub(r"[^A-Za-z0-9_-]+", "_", video.stem if video.is_file() else video.name).strip("_") or "video"
    return f"video_{stem}"


def _check_out(out: Path) -> None:
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise UsageError(f"--out {out}: exists and is not an empty folder")


def import_video(video: str | Path, out: str | Path, opts: ImportOptions = ImportOptions(),
                 progress: Callable[[int, int], None] | None = None,
                 say: Callable[[str], None] = print) -> ImportResult:
    """Write the log of `video` under `out` (a new or empty folder)."""
    video, out = Path(video), Path(out)
    tic = time.perf_counter()
    if opts.camera_height is not None and not 0.2 <= opts.camera_height <= 30.0:
        raise UsageError(f"--camera-height {opts.camera_height:g}: expected 0.2-30 m")
    if opts.pitch is not None and not -30.0 <= opts.pitch <= 70.0:
        raise UsageError(f"--pitch {opts.pitch:g}: expected -30 to 70 degrees (+ = looking down)")
    src = open_source(video, opts.fps)
    start, end = tick_window(src, opts.start, opts.end)
    fx, fy, cx, cy = cm.intrinsics(src.width, src.height, opts.fov, opts.intrinsics)
    _check_out(out)
    segment = opts.segment or segment_name(video)
    detector = PersonDetector(threads=opts.threads)
    refiner = BoxRefiner(threads=opts.threads)
    tracker = Tracker(opts.tracker)
    scale = min(1.0, DETECT_MAX_SIDE / max(src.width, src.height))
    det_w, det_h = int(round(src.width * scale)), int(round(src.height * scale))
    schedule = ScanSchedule(det_w, det_h, int(round(SCAN_EVERY_S * src.fps)), int(round(FINE_SCAN_EVERY_S * src.fps)))
    total = max(int(np.ceil((min(end, src.frames / src.fps) - start) * LOG_HZ)), 1)
    tick_frame: list[int] = []
    frame_time: dict[int, float] = {}
    pose = np.eye(4)
    with ww.SegmentWriter(out, segment) as w:
        for tick_ids, i, t, img in ticks(src, start, end):
            jpeg = _jpeg(img)
            for k in tick_ids:
                ts = _stamp(k)
                w.add("vehicle_pose", ww.vehicle_pose_row(ts, pose))
                w.add("camera_image", ww.camera_image_row(ts, CAMERA_NAME, jpeg, pose))
                tick_frame.append(i)
            if i in frame_time:  # the last frame again, for the ticks after it: already detected
                continue
            frame_time[i] = t
            small = img if scale == 1.0 else cv2.resize(img, (det_w, det_h), interpolation=cv2.INTER_AREA)
            predicted = tracker.predicted_boxes(t)
            wins = [around(b * scale) for b in predicted] + schedule.windows(i)
            found = detector.detect(small, wins) if wins else Detections.empty()
            refined = refiner.refine(img, worth_refining(found.scaled(1.0 / scale), predicted))
            tracker.update(i, t, refined.boxes, refined.feet, refined.scores)
            if progress is not None:
                progress(len(tick_frame), total)
        tracks = tracker.tracks(src.fps)
        if not tracks:
            raise InputError(f"{video}: no person found (no track of at least {opts.tracker.min_track_s:g} s)")
        base = cm.Camera(fx, fy, cx, cy, src.width, src.height, cm.DEFAULT_HEIGHT, 0.0)
        estimate = None
        if opts.camera_height is None or opts.pitch is None:
            estimate = _estimate(base, tracks, opts.person_height)
            say(estimate.describe())
        height = opts.camera_height if opts.camera_height is not None else estimate.height
        pitch = np.radians(opts.pitch) if opts.pitch is not None else estimate.pitch
        cam = cm.Camera(fx, fy, cx, cy, src.width, src.height, float(height), float(pitch))
        w.add("camera_calibration", ww.camera_calibration_row(CAMERA_NAME, cam.intrinsic(), cam.extrinsic(),
                                                              src.width, src.height))
        size = (NOMINAL_SIZE[0], NOMINAL_SIZE[1], opts.person_height)
        tf_arr = np.array(tick_frame)
        tt_arr = np.arange(len(tick_frame)) / LOG_HZ
        rows: dict[str, list[dict[str, Any]]] = {"camera_box": [], "lidar_box": [], "camera_to_lidar_box_association": []}
        per_track = []
        for tr in tracks:
            tb = track_boxes(tr, tf_arr, tt_arr, frame_time, cam, size)
            pid = f"person_{tr.uid:03d}"
            obj = f"{pid}-FRONT"
            for n, k in enumerate(tb.ticks):
                ts = _stamp(int(k))
                x0, y0, x1, y1 = np.clip(tb.box2d[n], [0, 0, 0, 0], [src.width, src.height, src.width, src.height])
                if x1 - x0 >= 2 and y1 - y0 >= 2:
                    rows["camera_box"].append(ww.camera_box_row(ts, CAMERA_NAME, obj, ((x0 + x1) / 2, (y0 + y1) / 2),
                                                                (x1 - x0, y1 - y0), TYPE_PEDESTRIAN))
                    rows["camera_to_lidar_box_association"].append(ww.association_row(ts, CAMERA_NAME, obj, pid))
                if np.isfinite(tb.centre[n]).all():
                    rows["lidar_box"].append(ww.lidar_box_row(ts, pid, tb.centre[n], size, float(tb.heading[n]),
                                                              TYPE_PEDESTRIAN, speed=tb.velocity[n]))
            per_track.append({"id": pid, "first_tick": int(tb.ticks[0]), "last_tick": int(tb.ticks[-1]),
                              "detected_frames": len(tr.boxes), "bridged_ticks": int(tb.bridged.sum()),
                              "feet_seen_frames": int(sum(tr.feet.values()))})
        for folder, rs in rows.items():
            w.declare(folder)
            w.add_rows(folder, sorted(rs, key=lambda r: r[TIMESTAMP]))
    meta = _metadata(video, src, start, end, segment, cam, estimate, opts, per_track, len(tick_frame), detector.calls)
    meta_path = out / METADATA_DIR / f"{segment}.json"
    write_json(meta_path, meta)
    return ImportResult(segment, len(tick_frame), len(tracks), cam, estimate, meta_path, time.perf_counter() - tic,
                        detector.calls)


def _stamp(k: int) -> int:
    return T0_MICROS + int(round(k * 1e6 / LOG_HZ))


def _jpeg(rgb: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
    if not ok:
        raise InputError("JPEG encoding of a frame failed")
    return buf.tobytes()


def _estimate(base: cm.Camera, tracks: list, person: float) -> cm.MountEstimate:
    foot, top, groups = [], [], []
    for g, tr in enumerate(tracks):
        for f, box in tr.boxes.items():
            if tr.feet[f]:
                foot.append((0.5 * (box[0] + box[2]), box[3]))
                top.append(box[1])
                groups.append(g)
    return cm.estimate_mount(base, np.array(foot).reshape(-1, 2), np.array(top), np.array(groups), person)


def _metadata(video: Path, src, start: float, end: float, segment: str, cam: cm.Camera,
              estimate: cm.MountEstimate | None, opts: ImportOptions, per_track: list, ticks_written: int,
              calls: int) -> dict[str, Any]:
    return {
        "kind": "video_import", "pacerplus_version": __version__, "segment": segment,
        "video": {"path": str(video), "fps": src.fps, "width": src.width, "height": src.height,
                  "start_s": start, "end_s": min(end, src.frames / src.fps)},
        "log_hz": LOG_HZ, "frames": ticks_written, "first_timestamp_micros": T0_MICROS,
        "camera": {"intrinsic": cam.intrinsic()[:4], "height_m": cam.mount_height,
                   "pitch_deg": float(np.degrees(cam.pitch)),
                   "intrinsics_from": "--intrinsics" if opts.intrinsics else f"--fov {opts.fov if opts.fov else cm.DEFAULT_FOV:g}",
                   "height_from": "--camera-height" if opts.camera_height is not None else "estimated from the people",
                   "pitch_from": "--pitch" if opts.pitch is not None else "estimated from the people",
                   "estimate": None if estimate is None else {**asdict(estimate), "pitch_deg": float(np.degrees(estimate.pitch)),
                                                              "person_height_m": opts.person_height}},
        "vehicle_pose": "static: identity (the camera does not move)",
        "boxes_3d": {"source": BOX_SOURCE, "size_m": [NOMINAL_SIZE[0], NOMINAL_SIZE[1], opts.person_height],
                     "heading": "from the smoothed motion"},
        "lidar": "none: the log has no LiDAR, terrain falls back to flat ground",
        "detector": {"model": "models/blazepose_detector.onnx", "calls": calls}, "tracks": per_track,
    }
