"""The ingest stage: a Waymo v2 segment -> frame index, calibrations, ego poses, pedestrian tracks.

Per segment, `ingest_segment` reads the log and builds the tables (columns:
data_schemas/artefacts/ingest_tables.columns.json), the calibrations and the segment summary;
`run` writes them (pacerplus.core.catalogue: FRAMES, EGO_POSES, TRACKS, BOXES2D, HKP_CAMERA,
HKP_LIDAR, CAMERAS, LIDAR, then SEGMENT). World-frame values are the Waymo world frame minus
`origin_shift` (segment.json). Pedestrians are TYPE_PEDESTRIAN lidar boxes, tracked by
laser_object_id.

Per pedestrian (``--pedestrian P``) it checks that pedestrian's track and writes TRACK, or fails
with the problem ingest found (e.g. NaN in its box), so the per-pedestrian stages of the other
pedestrians still run (docs/stages/ingest.md).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from pacerplus.core.artefacts import provenance, write_json, write_parquet
from pacerplus.core.catalogue import (
    BOXES2D,
    CAMERAS,
    EGO_POSES,
    FRAMES,
    HKP_CAMERA,
    HKP_LIDAR,
    LIDAR,
    SEGMENT,
    TRACK,
    TRACKS,
    Artefact,
    read_segment,
)
from pacerplus.core.errors import InputError
from pacerplus.core.names import UnsafeName, check_name, path_component
from pacerplus.core.paths import SCHEMA_DIR
from pacerplus.core.stage import StageContext
from pacerplus.io.waymo.plausibility import count_problems, format_counts, row_problems, speed_outliers
from pacerplus.io.waymo.reader import LidarCalibration, SegmentReader, transforms
from pacerplus.io.waymo.schema import (
    CAMERA,
    CAMERA_NAMES,
    CAMERA_OBJECT,
    COMPONENTS,
    LASER,
    LASER_NAMES,
    LASER_OBJECT,
    TIMESTAMP,
    TYPE_PEDESTRIAN,
)
from pacerplus.io.waymo.summary import lidar_points_per_frame
from pacerplus.stages.ingest.settings import IngestSettings

LOG = logging.getLogger(__name__)
COLUMNS_SPEC = SCHEMA_DIR / str(FRAMES.schema)
WORLD_FRAME = "Waymo world frame of the segment minus origin_shift (z up, metres)"
# Label components whose rows at a timestamp that is no frame are dropped and counted (segment.json).
LABEL_COMPONENTS = ("lidar_box", "camera_box", "camera_hkp", "lidar_hkp")


# ---- column specs --------------------------------------------------------------------------------

_TYPES = {"int8": pa.int8(), "int32": pa.int32(), "int64": pa.int64(), "float64": pa.float64(),
          "string": pa.string(), "bool": pa.bool_(), "list<float64>[16]": pa.list_(pa.float64(), 16)}


@lru_cache(maxsize=None)
def table_schema(name: str) -> pa.Schema:
    """Arrow schema of an ingest table from its column spec (the single source of the columns)."""
    spec = json.loads(COLUMNS_SPEC.read_text())["tables"][name]
    return pa.schema([pa.field(col, _TYPES[c["type"]]) for col, c in spec["columns"].items()])


def make_table(name: str, columns: dict[str, Any]) -> pa.Table:
    schema = table_schema(name)
    missing = set(schema.names) - set(columns)
    if missing:
        raise KeyError(f"{name}: columns {sorted(missing)} not given")
    arrays = [pa.array(_plain(columns[f.name]), type=f.type) for f in schema]
    return pa.Table.from_arrays(arrays, schema=schema)


def _plain(values: Any) -> Any:
    if isinstance(values, np.ndarray):
        if values.ndim == 2:
            return list(values)
        return values
    return values


# ---- geometry ------------------------------------------------------------------------------------

def wrap_angle(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi


def yaw_of(rotations: np.ndarray) -> np.ndarray:
    """Heading about +z of rotation matrices [N, 3, 3] (the image of +x)."""
    return np.arctan2(rotations[..., 1, 0], rotations[..., 0, 0])


def world_heading(heading_vehicle: np.ndarray, world_from_vehicle: np.ndarray) -> np.ndarray:
    d = np.stack([np.cos(heading_vehicle), np.sin(heading_vehicle), np.zeros_like(heading_vehicle)], axis=-1)
    dw = np.einsum("nij,nj->ni", world_from_vehicle[:, :3, :3], d)
    return wrap_angle(np.arctan2(dw[:, 1], dw[:, 0]))


def to_world(points: np.ndarray, world_from_vehicle: np.ndarray) -> np.ndarray:
    """[N, 3] vehicle-frame points with one pose each [N, 4, 4] -> world."""
    return np.einsum("nij,nj->ni", world_from_vehicle[:, :3, :3], points) + world_from_vehicle[:, :3, 3]


def box_corners(center: np.ndarray, size: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """[N, 8, 3] corners of upright boxes (vehicle frame)."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=np.float64)
    local = signs[None] * (size[:, None, :] / 2)
    c, s = np.cos(heading)[:, None], np.sin(heading)[:, None]
    x = c * local[..., 0] - s * local[..., 1]
    y = s * local[..., 0] + c * local[..., 1]
    return np.stack([x, y, local[..., 2]], axis=-1) + center[:, None, :]


def project_boxes(corners_vehicle: np.ndarray, camera: dict[str, Any], min_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Axis-aligned image boxes [N, 4] (u0, v0, u1, v1) of box corners seen by a pinhole camera
    (docs/CONVENTIONS.md projection, no distortion), clipped to the image; and which are kept [N]."""
    ext = np.asarray(camera["vehicle_from_camera"], dtype=np.float64)
    f_u, f_v, c_u, c_v = camera["intrinsic_vector"][:4]
    cam = np.einsum("nkj,ji->nki", corners_vehicle - ext[:3, 3], ext[:3, :3])
    in_front = (cam[..., 0] > 0.1).all(axis=1)
    x = np.maximum(cam[..., 0], 0.1)
    u = c_u - f_u * cam[..., 1] / x
    v = c_v - f_v * cam[..., 2] / x
    box = np.stack([u.min(1), v.min(1), u.max(1), v.max(1)], axis=1)
    box = np.clip(box, 0, [camera["width"], camera["height"], camera["width"], camera["height"]])
    keep = in_front & (box[:, 2] - box[:, 0] >= min_px) & (box[:, 3] - box[:, 1] >= min_px)
    return box, keep


# ---- reading the segment -------------------------------------------------------------------------

@dataclass
class FrameBase:
    timestamps: np.ndarray  # [F] int64 sorted
    world_from_vehicle: np.ndarray  # [F, 4, 4], origin-shifted
    origin_shift: np.ndarray  # [3]

    @property
    def t(self) -> np.ndarray:
        return self.timestamps / 1e6

    def match(self, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Frame index of each timestamp [N] int32 (0 where none) and whether it is a frame [N] bool."""
        stamps = np.asarray(stamps, np.int64)
        idx = np.minimum(np.searchsorted(self.timestamps, stamps), len(self.timestamps) - 1)
        ok = self.timestamps[idx] == stamps
        return np.where(ok, idx, 0).astype(np.int32), ok

    def index_of(self, stamps: np.ndarray, path: str) -> np.ndarray:
        idx, ok = self.match(stamps)
        if not ok.all():
            raise InputError(f"{path}: {TIMESTAMP} {int(np.asarray(stamps)[~ok][0])} is not a frame of vehicle_pose")
        return idx


def in_frames(table: pa.Table, base: FrameBase, component: str, path: str, unmatched: dict[str, int]) -> pa.Table:
    """The rows of a label table whose timestamp is a frame of vehicle_pose; the others are dropped,
    counted in `unmatched[component]` and logged (one bad label timestamp never fails the segment)."""
    stamps = table.column(TIMESTAMP).to_numpy()
    _, ok = base.match(stamps) if len(stamps) else (None, np.ones(0, bool))
    unmatched[component] = unmatched.get(component, 0) + int((~ok).sum())
    if ok.all():
        return table
    LOG.warning("%s: %d row(s) dropped: their %s is not a frame of vehicle_pose (first: %d)", path,
                int((~ok).sum()), TIMESTAMP, int(stamps[~ok][0]))
    return table.filter(pa.array(ok))


def frame_base(reader: SegmentReader, cfg: IngestSettings) -> FrameBase:
    spec = COMPONENTS["vehicle_pose"]
    table = reader.read("vehicle_pose")
    path = reader.path("vehicle_pose")
    if table.num_rows == 0:
        raise InputError(f"{path}: no frames (vehicle_pose is empty)")
    ts = table.column(TIMESTAMP).to_numpy()
    poses = transforms(table, spec.col("world_from_vehicle.transform"))
    order = np.argsort(ts, kind="stable")
    ts, poses = ts[order], poses[order]
    if np.any(np.diff(ts) == 0):
        raise InputError(f"{path}: duplicate {TIMESTAMP} {int(ts[np.flatnonzero(np.diff(ts) == 0)[0]])}")
    if not np.isfinite(poses).all():
        raise InputError(f"{path}: non-finite world_from_vehicle.transform")
    shift = poses[0, :3, 3].copy() if cfg.origin_shift == "first_pose" else np.zeros(3)
    poses = poses.copy()
    poses[:, :3, 3] -= shift
    return FrameBase(ts, poses, shift)


def camera_calibrations(reader: SegmentReader) -> list[dict[str, Any]]:
    spec = COMPONENTS["camera_calibration"]
    table = reader.read("camera_calibration")
    ext = transforms(table, spec.col("extrinsic.transform"))
    keys = ("f_u", "f_v", "c_u", "c_v", "k1", "k2", "p1", "p2", "k3")
    intr = {k: table.column(spec.col(f"intrinsic.{k}")).to_pylist() for k in keys}
    cams = []
    for i, name in enumerate(table.column(CAMERA).to_pylist()):
        vec = [float(intr[k][i]) for k in keys]
        cams.append({
            "camera_name": int(name), "name": CAMERA_NAMES.get(int(name), str(name)),
            "width": int(table.column(spec.col("width"))[i].as_py()),
            "height": int(table.column(spec.col("height"))[i].as_py()),
            "intrinsic": dict(zip(keys, vec)), "intrinsic_vector": vec,
            "vehicle_from_camera": ext[i].tolist(),
            "rolling_shutter_direction": int(table.column(spec.col("rolling_shutter_direction"))[i].as_py() or 0),
        })
    return sorted(cams, key=lambda c: c["camera_name"])


def frames_table(reader: SegmentReader, base: FrameBase) -> pa.Table:
    cams = reader.read("camera_image", [TIMESTAMP, CAMERA])
    lidar_stamps = reader.read("lidar", [TIMESTAMP]).column(TIMESTAMP).to_numpy() if reader.has_lidar else np.zeros(0, np.int64)
    present = {}
    for num, name in CAMERA_NAMES.items():
        stamps = cams.filter(pc.equal(cams.column(CAMERA), num)).column(TIMESTAMP).to_numpy()
        present[f"image_{name}"] = np.isin(base.timestamps, stamps)
    t = base.t
    return make_table(FRAMES.name, {
        "frame_index": np.arange(len(t), dtype=np.int32), "timestamp_micros": base.timestamps, "t": t,
        "t_rel": (base.timestamps - base.timestamps[0]) / 1e6,
        "lidar": np.isin(base.timestamps, lidar_stamps), **present,
    })


def ego_table(base: FrameBase) -> pa.Table:
    p = base.world_from_vehicle
    return make_table(EGO_POSES.name, {
        "frame_index": np.arange(len(p), dtype=np.int32), "timestamp_micros": base.timestamps, "t": base.t,
        "world_from_vehicle": p.reshape(-1, 16), "x": p[:, 0, 3], "y": p[:, 1, 3], "z": p[:, 2, 3],
        "yaw": yaw_of(p[:, :3, :3]),
    })


@dataclass
class Tracks:
    table: pa.Table  # tracks.parquet
    errors: dict[str, str]  # pedestrian -> bad-input message
    vehicle_boxes: dict[str, np.ndarray]  # pedestrian -> [n, 7] centre, size, heading (vehicle frame)
    implausible: dict[str, dict[str, int]]  # pedestrian -> boxes dropped per problem (plausibility.BOX_PROBLEMS)


def pedestrian_tracks(reader: SegmentReader, base: FrameBase, cfg: IngestSettings, unmatched: dict[str, int]) -> Tracks:
    """Pedestrian boxes in the world frame. Implausible boxes (plausibility.py) are dropped and
    counted per pedestrian; a pedestrian left with fewer than `min_track_frames` boxes by that is
    an error naming the counts. Two boxes in one frame is an error."""
    spec = COMPONENTS["lidar_box"]
    path = str(reader.path("lidar_box"))
    boxes = reader.read("lidar_box")
    boxes = boxes.filter(pc.equal(boxes.column(spec.col("type")), TYPE_PEDESTRIAN))
    boxes = in_frames(boxes, base, "lidar_box", path, unmatched)
    ids = np.array(boxes.column(LASER_OBJECT).to_pylist(), dtype=object)
    stamps = boxes.column(TIMESTAMP).to_numpy()
    num = lambda p: np.asarray(boxes.column(spec.col(p)).to_numpy(zero_copy_only=False), dtype=np.float64)  # noqa: E731
    center = np.stack([num(f"box.center.{a}") for a in "xyz"], axis=1)
    size = np.stack([num(f"box.size.{a}") for a in "xyz"], axis=1)
    heading = num("box.heading")
    speed = np.stack([num(f"speed.{a}") for a in "xyz"], axis=1)  # nulls -> nan
    npts = np.asarray(boxes.column(spec.col("num_lidar_points_in_box")).fill_null(0).to_numpy(), dtype=np.int64)
    errors: dict[str, str] = {}
    frame = base.index_of(stamps, path) if len(stamps) else np.zeros(0, np.int32)
    order = np.lexsort((frame, ids.astype(str))) if len(ids) else np.zeros(0, np.int64)
    dup = (ids[order][1:] == ids[order][:-1]) & (frame[order][1:] == frame[order][:-1])
    for i in order[1:][dup]:
        errors.setdefault(str(ids[i]), f"{path}: pedestrian {ids[i]}: two boxes at {TIMESTAMP} {int(stamps[i])}")
    problems = row_problems(center, size, heading, cfg.box_limits)
    ok = problems == ""
    center_all_w = to_world(np.where(ok[:, None], center, 0.0), base.world_from_vehicle[frame]) if len(ids) else np.zeros((0, 3))
    implausible: dict[str, dict[str, int]] = {}
    for pid in (np.unique(ids[order]) if len(ids) else []):
        sel = order[ids[order] == pid]
        fine = sel[ok[sel]]
        problems[fine[speed_outliers(base.t[frame[fine]], center_all_w[fine], cfg.max_box_speed)]] = "speed"
        counts = count_problems(problems[sel])
        if not any(counts.values()):
            continue
        implausible[str(pid)] = counts
        first = sel[problems[sel] != ""][0]
        left = int((problems[sel] == "").sum())
        what = {"non_finite": "non-finite or non-positive box (center/size/heading)",
                "size": f"box side over ingest.max_box_size={cfg.max_box_size:g} m",
                "range": f"box farther than ingest.max_box_range={cfg.max_box_range:g} m from the vehicle",
                "speed": f"box reached faster than ingest.max_box_speed={cfg.max_box_speed:g} m/s"}[problems[first]]
        msg = (f"{path}: pedestrian {pid}: {what} at {TIMESTAMP} {int(stamps[first])}; {len(sel) - left} of {len(sel)} "
               f"boxes dropped as implausible ({format_counts(counts)})")
        if left < cfg.min_track_frames:
            errors.setdefault(str(pid), f"{msg}, {left} left, fewer than ingest.min_track_frames={cfg.min_track_frames}")
        else:
            LOG.warning("%s", msg)
    bad = problems != ""
    keep = order[~bad[order]]
    ids, stamps, frame = ids[keep], stamps[keep], frame[keep]
    center, size, heading, speed, npts = center[keep], size[keep], heading[keep], speed[keep], npts[keep]
    poses = base.world_from_vehicle[frame]
    center_w = to_world(center, poses)
    heading_w = world_heading(heading, poses)
    labelled = np.isfinite(speed).all(axis=1)
    speed_w = np.einsum("nij,nj->ni", poses[:, :3, :3], np.nan_to_num(speed))
    t = base.t[frame]
    for pid in np.unique(ids):
        sel = np.flatnonzero(ids == pid)
        need = sel[~labelled[sel]]
        if len(need):
            est = np.gradient(center_w[sel], t[sel], axis=0) if len(sel) > 1 else np.zeros((len(sel), 3))
            speed_w[need] = est[~labelled[sel]]
    table = make_table(TRACKS.name, {
        "frame_index": frame, "timestamp_micros": stamps, "t": t, "laser_object_id": ids.astype(str).tolist(),
        "center_x": center_w[:, 0], "center_y": center_w[:, 1], "center_z": center_w[:, 2],
        "length": size[:, 0], "width": size[:, 1], "height": size[:, 2], "heading": heading_w,
        "speed_x": speed_w[:, 0], "speed_y": speed_w[:, 1], "speed_z": speed_w[:, 2], "speed_from_label": labelled,
        "center_vehicle_x": center[:, 0], "center_vehicle_y": center[:, 1], "center_vehicle_z": center[:, 2],
        "heading_vehicle": heading, "num_lidar_points": npts,
    })
    vboxes = {str(pid): np.column_stack([center, size, heading])[ids == pid] for pid in np.unique(ids)}
    return Tracks(table, errors, vboxes, implausible)


def _association(reader: SegmentReader) -> dict[tuple[int, int, str], str]:
    """(timestamp, camera, camera_object_id) -> laser_object_id."""
    if not reader.has("camera_to_lidar_box_association"):
        return {}
    t = reader.read("camera_to_lidar_box_association")
    return {
        (int(ts), int(cam), str(co)): str(lo)
        for ts, cam, co, lo in zip(t.column(TIMESTAMP).to_pylist(), t.column(CAMERA).to_pylist(),
                                   t.column(CAMERA_OBJECT).to_pylist(), t.column(LASER_OBJECT).to_pylist())
    }


def boxes2d_table(reader: SegmentReader, base: FrameBase, tracks: Tracks, cameras: list[dict[str, Any]],
                  cfg: IngestSettings, unmatched: dict[str, int]) -> tuple[pa.Table, str]:
    assoc = _association(reader)
    mode = cfg.boxes2d
    if mode == "auto":
        mode = "camera_box" if assoc else "projected"
    rows: dict[str, list] = {k: [] for k in table_schema(BOXES2D.name).names}
    if mode == "camera_box":
        spec = COMPONENTS["camera_box"]
        path = str(reader.path("camera_box"))
        t = in_frames(reader.read("camera_box"), base, "camera_box", path, unmatched)
        stamps = t.column(TIMESTAMP).to_numpy()
        frames = base.index_of(stamps, path) if len(stamps) else np.zeros(0, np.int32)
        vals = {k: t.column(spec.col(k)).to_pylist() for k in ("box.center.x", "box.center.y", "box.size.x", "box.size.y")}
        for i, (ts, cam, co) in enumerate(zip(stamps.tolist(), t.column(CAMERA).to_pylist(), t.column(CAMERA_OBJECT).to_pylist())):
            pid = assoc.get((int(ts), int(cam), str(co)))
            if pid is None:
                continue
            box = [vals[k][i] for k in ("box.center.x", "box.center.y", "box.size.x", "box.size.y")]
            if not all(v is not None and np.isfinite(v) for v in box):
                tracks.errors.setdefault(pid, f"{path}: pedestrian {pid}: non-finite 2D box at {TIMESTAMP} {ts}")
                continue
            _add_box(rows, int(frames[i]), ts, base.t[frames[i]], int(cam), pid, str(co), *box, "camera_box")
    elif mode == "projected":
        tr = tracks.table
        ids = tr.column("laser_object_id").to_pylist()
        frames = tr.column("frame_index").to_numpy()
        stamps = tr.column("timestamp_micros").to_numpy()
        vb = np.concatenate([tracks.vehicle_boxes[p] for p in sorted(tracks.vehicle_boxes)]) if ids else np.zeros((0, 7))
        corners = box_corners(vb[:, :3], vb[:, 3:6], vb[:, 6])
        for cam in cameras:
            box, keep = project_boxes(corners, cam, cfg.min_box2d_px)
            for i in np.flatnonzero(keep):
                b = box[i]
                _add_box(rows, int(frames[i]), int(stamps[i]), base.t[frames[i]], cam["camera_name"], ids[i], None,
                         (b[0] + b[2]) / 2, (b[1] + b[3]) / 2, b[2] - b[0], b[3] - b[1], "projected")
    table = make_table(BOXES2D.name, rows)
    order = pc.sort_indices(table, [("laser_object_id", "ascending"), ("frame_index", "ascending"),
                                    ("camera_name", "ascending")])
    return table.take(order), mode


def _add_box(rows: dict[str, list], frame: int, ts: int, t: float, cam: int, pid: str, co: str | None,
             cu: float, cv: float, su: float, sv: float, source: str) -> None:
    for k, v in (("frame_index", frame), ("timestamp_micros", ts), ("t", t), ("camera_name", cam),
                 ("camera", CAMERA_NAMES.get(cam, str(cam))), ("laser_object_id", pid), ("camera_object_id", co),
                 ("center_u", cu), ("center_v", cv), ("width_px", su), ("height_px", sv), ("source", source)):
        rows[k].append(v)


def _explode(t: pa.Table, prefix: str, fields: list[str]) -> dict[str, np.ndarray]:
    """Flatten the per-object keypoint lists of a keypoint component: one entry per keypoint."""
    types = t.column(f"{prefix}.type").combine_chunks()
    counts = pc.list_value_length(types).fill_null(0).to_numpy()
    out = {"row": np.repeat(np.arange(t.num_rows), counts), "type": types.flatten().to_numpy()}
    for f in fields:
        col = t.column(f"{prefix}.{f}").combine_chunks()
        lens = pc.list_value_length(col).fill_null(0).to_numpy()
        flat = col.flatten().to_numpy(zero_copy_only=False)
        if np.array_equal(lens, counts):
            out[f] = flat
        elif not lens.any():
            out[f] = np.full(int(counts.sum()), np.nan if flat.dtype.kind == "f" else False)
        else:
            raise InputError(f"'{prefix}.{f}' has {int(lens.sum())} values for {int(counts.sum())} keypoints")
    return out


def _read_keypoints(reader: SegmentReader, component: str, list_field: str, fields: list[str], base: FrameBase,
                    unmatched: dict[str, int]) -> tuple[pa.Table, str, dict[str, np.ndarray]]:
    """A keypoint component's table (rows at frames of vehicle_pose), its path, and its repeated
    keypoint fields exploded per keypoint."""
    path = str(reader.path(component))
    t = in_frames(reader.read_or_empty(component), base, component, path, unmatched)
    try:
        return t, path, _explode(t, COMPONENTS[component].col(list_field), fields)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from exc


def hkp_camera_table(reader: SegmentReader, base: FrameBase, unmatched: dict[str, int]) -> pa.Table:
    t, path, kp = _read_keypoints(reader, "camera_hkp", "camera_keypoints[*]", [
        "keypoint_2d.location_px.x", "keypoint_2d.location_px.y", "keypoint_2d.visibility.is_occluded",
        "keypoint_3d.location_m.x", "keypoint_3d.location_m.y", "keypoint_3d.location_m.z"], base, unmatched)
    row = kp["row"]
    stamps = t.column(TIMESTAMP).to_numpy()[row]
    cams = t.column(CAMERA).to_numpy()[row]
    cobj = np.array(t.column(CAMERA_OBJECT).to_pylist(), dtype=object)[row]
    assoc = _association(reader)
    pid = [assoc.get((int(a), int(b), str(c))) for a, b, c in zip(stamps, cams, cobj)]
    frames = base.index_of(stamps, path) if len(stamps) else np.zeros(0, np.int32)
    nan_none = lambda a: [None if not np.isfinite(v) else float(v) for v in a]  # noqa: E731
    table = make_table(HKP_CAMERA.name, {
        "frame_index": frames, "timestamp_micros": stamps, "t": base.t[frames], "camera_name": cams.astype(np.int8),
        "camera_object_id": cobj.astype(str).tolist(), "laser_object_id": pid, "type": kp["type"].astype(np.int8),
        "u": kp["keypoint_2d.location_px.x"].astype(np.float64), "v": kp["keypoint_2d.location_px.y"].astype(np.float64),
        "occluded": kp["keypoint_2d.visibility.is_occluded"].astype(bool),
        "x_camera": nan_none(kp["keypoint_3d.location_m.x"]), "y_camera": nan_none(kp["keypoint_3d.location_m.y"]),
        "z_camera": nan_none(kp["keypoint_3d.location_m.z"]),
    })
    order = pc.sort_indices(table, [("camera_object_id", "ascending"), ("frame_index", "ascending"),
                                    ("camera_name", "ascending"), ("type", "ascending")])
    return table.take(order)


def hkp_lidar_table(reader: SegmentReader, base: FrameBase, unmatched: dict[str, int]) -> pa.Table:
    t, path, kp = _read_keypoints(reader, "lidar_hkp", "lidar_keypoints[*]", [
        "keypoint_3d.location_m.x", "keypoint_3d.location_m.y", "keypoint_3d.location_m.z",
        "keypoint_3d.visibility.is_occluded"], base, unmatched)
    row = kp["row"]
    stamps = t.column(TIMESTAMP).to_numpy()[row]
    ids = np.array(t.column(LASER_OBJECT).to_pylist(), dtype=object)[row]
    frames = base.index_of(stamps, path) if len(stamps) else np.zeros(0, np.int32)
    xyz_v = np.stack([kp[f"keypoint_3d.location_m.{a}"] for a in "xyz"], axis=1).astype(np.float64)
    xyz_w = to_world(xyz_v, base.world_from_vehicle[frames]) if len(frames) else np.zeros((0, 3))
    table = make_table(HKP_LIDAR.name, {
        "frame_index": frames, "timestamp_micros": stamps, "t": base.t[frames], "laser_object_id": ids.astype(str).tolist(),
        "type": kp["type"].astype(np.int8), "x": xyz_w[:, 0], "y": xyz_w[:, 1], "z": xyz_w[:, 2],
        "x_vehicle": xyz_v[:, 0], "y_vehicle": xyz_v[:, 1], "z_vehicle": xyz_v[:, 2],
        "occluded": kp["keypoint_3d.visibility.is_occluded"].astype(bool),
    })
    order = pc.sort_indices(table, [("laser_object_id", "ascending"), ("frame_index", "ascending"), ("type", "ascending")])
    return table.take(order)


def lidar_info(reader: SegmentReader, cfg: IngestSettings) -> dict[str, Any]:
    """lidar.json's content; a log without LiDAR gets no lasers and `has_lidar: false`."""
    if not reader.has_lidar:
        LOG.warning("%s: the log has no LiDAR for segment %s (camera only): lidar.json lists no lasers",
                    reader.path("lidar"), reader.segment)
        return {"has_lidar": False, "lasers": [], "has_lidar_pose": reader.has("lidar_pose")}
    calib = LidarCalibration(reader)
    counts = lidar_points_per_frame(reader) if cfg.count_lidar_points else {}
    spec = COMPONENTS["lidar"]
    shapes: dict[int, list[int]] = {}
    first = next(reader.iter_row_groups("lidar", [LASER, spec.col("range_image_return1.shape")]), None)
    if first is not None:
        for laser, shape in zip(first.column(LASER).to_pylist(), first.column(spec.col("range_image_return1.shape")).to_pylist()):
            shapes.setdefault(int(laser), shape)
    lasers = []
    for laser in calib.lasers:
        lo, hi, values = calib.raw(laser)
        c = counts.get(laser, [])
        lasers.append({
            "laser_name": laser, "name": LASER_NAMES.get(laser, str(laser)),
            "vehicle_from_lidar": calib.extrinsic[laser].tolist(),
            "beam_inclination": {"min": float(lo), "max": float(hi), "values": values},
            "range_image_shape": shapes.get(laser), "frames": len(c),
            "points_per_frame_mean": float(np.mean(c)) if c else 0.0,
        })
    return {"has_lidar": True, "lasers": lasers, "has_lidar_pose": reader.has("lidar_pose")}


def pedestrian_info(tracks: pa.Table, boxes2d: pa.Table, hkp_cam: pa.Table, hkp_lidar: pa.Table) -> dict[str, dict]:
    def frame_counts(t: pa.Table, col: str = "laser_object_id") -> dict[str, int]:
        pairs = {(p, f) for p, f in zip(t.column(col).to_pylist(), t.column("frame_index").to_pylist()) if p is not None}
        out: dict[str, int] = {}
        for p, _ in pairs:
            out[p] = out.get(p, 0) + 1
        return out

    n_frames = frame_counts(tracks)
    n_boxes: dict[str, int] = {}
    for p in boxes2d.column("laser_object_id").to_pylist():
        n_boxes[p] = n_boxes.get(p, 0) + 1
    cam_kp, lidar_kp = frame_counts(hkp_cam), frame_counts(hkp_lidar)
    ids = tracks.column("laser_object_id").to_pylist()
    t = tracks.column("t").to_pylist()
    info = {}
    for pid in sorted(n_frames):
        ts = [x for p, x in zip(ids, t) if p == pid]
        info[pid] = {"frames": n_frames[pid], "first_t": min(ts), "last_t": max(ts), "boxes2d": n_boxes.get(pid, 0),
                     "camera_keypoint_frames": cam_kp.get(pid, 0), "lidar_keypoint_frames": lidar_kp.get(pid, 0)}
    return info


def refused_ids(ids: set[str]) -> dict[str, str]:
    """Pedestrian ids that cannot name a folder (pacerplus.core.names), each with why."""
    refused = {}
    for pid in sorted(ids):
        try:
            check_name(pid, "pedestrian id")
        except UnsafeName as exc:
            refused[pid] = f"{exc}: this pedestrian is left out"
    return refused


# ---- the stage -----------------------------------------------------------------------------------

@dataclass
class Ingested:
    """What `ingest_segment` built: the tables, calibrations and the segment summary (without provenance)."""

    tables: dict[Artefact, pa.Table]  # FRAMES, EGO_POSES, TRACKS, BOXES2D, HKP_CAMERA, HKP_LIDAR, in write order
    cameras: list[dict[str, Any]]
    lidar: dict[str, Any]
    segment: dict[str, Any]  # segment.json after the provenance and segment name
    errors: dict[str, str]  # pedestrian -> bad-input message
    refused: dict[str, str]  # pedestrian -> why its id cannot name a folder


def ingest_segment(reader: SegmentReader, cfg: IngestSettings) -> Ingested:
    """Read the segment's log and build every segment-level artefact's content."""
    base = frame_base(reader, cfg)
    cameras = camera_calibrations(reader)
    unmatched = {c: 0 for c in LABEL_COMPONENTS}
    tracks = pedestrian_tracks(reader, base, cfg, unmatched)
    if cfg.boxes2d == "none":
        boxes2d, source = make_table(BOXES2D.name, {k: [] for k in table_schema(BOXES2D.name).names}), "none"
    else:
        boxes2d, source = boxes2d_table(reader, base, tracks, cameras, cfg, unmatched)
    hkp_cam = hkp_camera_table(reader, base, unmatched)
    hkp_lidar = hkp_lidar_table(reader, base, unmatched)
    info = pedestrian_info(tracks.table, boxes2d, hkp_cam, hkp_lidar)
    dropped = {p: f"seen in {i['frames']} frames, fewer than ingest.min_track_frames={cfg.min_track_frames}"
               for p, i in info.items() if i["frames"] < cfg.min_track_frames and p not in tracks.errors}
    refused = refused_ids(set(info) | set(tracks.errors))
    pedestrians = sorted(p for p in set(info) | set(tracks.errors) if p not in dropped and p not in refused)
    lidar = lidar_info(reader, cfg)
    tables = {FRAMES: frames_table(reader, base), EGO_POSES: ego_table(base), TRACKS: tracks.table, BOXES2D: boxes2d,
              HKP_CAMERA: hkp_cam, HKP_LIDAR: hkp_lidar}
    ts = base.timestamps
    duration = float((ts[-1] - ts[0]) / 1e6)
    segment = {
        "frames": int(len(ts)), "duration_s": duration, "t0": float(ts[0] / 1e6), "t0_micros": int(ts[0]),
        "frame_rate_hz": float((len(ts) - 1) / duration) if duration > 0 else 10.0,
        "origin_shift": base.origin_shift.tolist(), "world_frame": WORLD_FRAME,
        "cameras": [c["name"] for c in cameras], "lasers": [las["name"] for las in lidar["lasers"]],
        "pedestrians": pedestrians, "pedestrian_dirs": {p: path_component(p) for p in pedestrians},
        "refused_pedestrians": refused, "pedestrian_info": info, "dropped_pedestrians": dropped,
        "pedestrian_errors": dict(sorted(tracks.errors.items())), "boxes2d_source": source,
        "implausible_boxes": dict(sorted(tracks.implausible.items())), "rows_not_in_frames": unmatched,
    }
    return Ingested(tables, cameras, lidar, segment, tracks.errors, refused)


def run(ctx: StageContext) -> None:
    if ctx.pedestrian is not None:
        run_pedestrian(ctx)
        return
    cfg = ctx.settings(IngestSettings)
    result = ingest_segment(SegmentReader(ctx.log_dir, ctx.segment), cfg)
    meta = {**provenance(ctx.config), "segment": ctx.segment}
    for artefact, table in result.tables.items():
        write_parquet(ctx.path(artefact), table, meta)
    write_json(ctx.path(CAMERAS), {**meta, "cameras": result.cameras}, schema=CAMERAS.schema)
    write_json(ctx.path(LIDAR), {**meta, **result.lidar}, schema=LIDAR.schema)
    for pid, msg in sorted(result.errors.items()):
        LOG.warning("%s", msg)
    for msg in result.refused.values():
        LOG.warning("%s", msg)
    # segment.json last: its presence means the stage finished (the Snakefile's checkpoint).
    write_json(ctx.path(SEGMENT), {**meta, **result.segment}, schema=SEGMENT.schema)


def check_pedestrian(segment: dict[str, Any], pid: str, where: str, segment_name: str) -> dict[str, Any]:
    """The pedestrian's info from segment.json, or InputError naming the problem ingest found."""
    if pid in segment["pedestrian_errors"]:
        raise InputError(segment["pedestrian_errors"][pid])
    if pid not in segment["pedestrians"]:
        known = ", ".join(segment["pedestrians"][:10]) or "none"
        raise InputError(f"{where}: no pedestrian '{pid}' in segment {segment_name} (known: {known})")
    return segment["pedestrian_info"][pid]


def run_pedestrian(ctx: StageContext) -> None:
    """Check one pedestrian's ingested track; write TRACK or fail naming the problem."""
    pid = ctx.pedestrian
    assert pid is not None
    info = check_pedestrian(read_segment(ctx.segment_dir), pid, str(ctx.path(SEGMENT)), ctx.segment)
    write_json(ctx.path(TRACK), {**provenance(ctx.config), "segment": ctx.segment, "pedestrian": pid,
                                 "frames": info["frames"], "first_t": info["first_t"], "last_t": info["last_t"]},
               schema=TRACK.schema)
