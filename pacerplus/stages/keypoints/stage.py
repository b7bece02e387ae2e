"""The keypoints stage: per pedestrian, per log frame, 24-joint keypoints with confidence.

Inputs: ingest's TRACKS, BOXES2D, CAMERAS (and EGO_POSES for the left/right check); camera
images streamed from the log's camera_image component. For every frame of the pedestrian's track the camera
where it is best seen is chosen (largest box area inside the image, times the share of the box
that is inside), the box is cropped with margin at the model's aspect ratio, all crops are run
through the model in batches, and results are mapped back to image pixels.

Output: KEYPOINTS (docs/INTERFACES.md; frames without a usable box have camera -1, conf 0 and
NaN coordinates) and KEYPOINT_OVERLAY pictures for a sample of frames. `run` = read_inputs ->
estimate -> write.
A pedestrian with no usable box in any frame is an InputError naming it (its job fails; the run's
other pedestrians go on). Every needed image is checked (`pacerplus.io.waymo.images`:
missing, empty, undecodable, decoded with a libjpeg warning, not the calibrated size): a bad
frame is skipped (camera -1) and counted in the metadata's `frames_bad_image`; the pedestrian
fails only when fewer than `keypoints.min_good_share` of its frames with a box remain.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import cv2
import numpy as np
import pyarrow.compute as pc

from pacerplus.core.artefacts import provenance, read_json, read_parquet, write_npz, write_png
from pacerplus.core.catalogue import BOXES2D, CAMERAS, EGO_POSES, KEYPOINT_OVERLAY, KEYPOINTS, TRACKS
from pacerplus.core.config import validate
from pacerplus.core.errors import InputError
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.resources import job_threads
from pacerplus.core.stage import StageContext
from pacerplus.io.waymo.images import decode_checked, format_counts, problem_counts
from pacerplus.io.waymo.reader import SegmentReader
from pacerplus.io.waymo.schema import CAMERA, CAMERA_NAMES, TIMESTAMP
from pacerplus.stages.keypoints.crops import Crop, whole_image_box
from pacerplus.stages.keypoints.facing import (
    detected_left_offset,
    expected_left_offset,
    mirror_index,
    needs_swap,
    swap_left_right,
)
from pacerplus.stages.keypoints.overlay import crop_view, draw_skeleton, enlarged
from pacerplus.stages.keypoints.predict import KeypointEstimator, Keypoints
from pacerplus.stages.keypoints.settings import KeypointsSettings

log = logging.getLogger(__name__)
IMAGE_COLUMN = "[CameraImageComponent].image"
META_SCHEMA = str(KEYPOINTS.schema)


@dataclass(frozen=True)
class FrameChoice:
    """The camera and box chosen for one log frame of a pedestrian."""

    frame_index: int
    timestamp_micros: int
    camera_name: int
    box: np.ndarray  # (x0, y0, x1, y1) image px


def box_score(box: np.ndarray, width: int, height: int) -> float:
    """Visible box area times the share of the box inside the image (truncated boxes lose)."""
    x0, y0, x1, y1 = box
    area = max(x1 - x0, 0.0) * max(y1 - y0, 0.0)
    cx0, cy0, cx1, cy1 = max(x0, 0.0), max(y0, 0.0), min(x1, float(width)), min(y1, float(height))
    inside = max(cx1 - cx0, 0.0) * max(cy1 - cy0, 0.0)
    return inside * (inside / area) if area > 0 else 0.0


def choose_cameras(boxes: dict[str, np.ndarray], sizes: dict[int, tuple[int, int]], min_height: float) -> dict[int, tuple[int, np.ndarray]]:
    """frame_index -> (camera_name, box) of the best-seen camera, for boxes tall enough."""
    best: dict[int, tuple[float, int, np.ndarray]] = {}
    for fi, cam, u, v, w, h in zip(
        boxes["frame_index"], boxes["camera_name"], boxes["center_u"], boxes["center_v"], boxes["width_px"], boxes["height_px"]
    ):
        if not np.isfinite([u, v, w, h]).all() or h < min_height or int(cam) not in sizes:
            continue
        box = np.array([u - w / 2, v - h / 2, u + w / 2, v + h / 2])
        score = box_score(box, *sizes[int(cam)])
        # Ties go to the lower camera number, so the choice does not depend on row order.
        key = (score, -int(cam))
        if score > 0 and (int(fi) not in best or key > (best[int(fi)][0], -best[int(fi)][1])):
            best[int(fi)] = (score, int(cam), box)
    return {fi: (cam, box) for fi, (_, cam, box) in best.items()}


def other_views(boxes: dict[str, np.ndarray], sizes: dict[int, tuple[int, int]], min_height: float, min_share: float,
                best: dict[int, tuple[int, np.ndarray]]) -> dict[int, list[tuple[int, np.ndarray]]]:
    """frame_index -> [(camera_name, box)] of every usable camera but the best one (`best`, from
    `choose_cameras`): tall enough, and at least `min_share` of the box inside the image; by camera."""
    out: dict[int, list[tuple[int, np.ndarray]]] = {}
    for fi, cam, u, v, w, h in zip(
        boxes["frame_index"], boxes["camera_name"], boxes["center_u"], boxes["center_v"], boxes["width_px"], boxes["height_px"]
    ):
        fi, cam = int(fi), int(cam)
        if not np.isfinite([u, v, w, h]).all() or h < min_height or cam not in sizes or fi not in best or best[fi][0] == cam:
            continue
        box = np.array([u - w / 2, v - h / 2, u + w / 2, v + h / 2])
        area = max(w * h, 1e-9)
        if box_score(box, *sizes[cam]) / area >= min_share ** 2 and all(c != cam for c, _ in out.get(fi, [])):
            out.setdefault(fi, []).append((cam, box))
    return {fi: sorted(v, key=lambda cb: cb[0]) for fi, v in out.items()}


def why_never_usable(boxes: dict[str, np.ndarray], frame_index: np.ndarray, sizes: dict[int, tuple[int, int]],
                     min_height: float) -> str:
    """Why no frame of a track has a usable box: per track frame, its best reason across cameras
    (a tall-enough box outside every image beats a too-small one, which beats no box at all)."""
    rank: dict[int, int] = {}  # frame -> 0 no finite box, 1 too small, 2 outside every image
    n = len(boxes.get("frame_index", []))
    for fi, cam, u, v, w, h in zip(*(boxes[k] if n else [] for k in
                                     ("frame_index", "camera_name", "center_u", "center_v", "width_px", "height_px"))):
        r = 0 if not np.isfinite([u, v, w, h]).all() else 1 if h < min_height else 2
        rank[int(fi)] = max(rank.get(int(fi), 0), r)
    counts = np.bincount([rank.get(int(fi), 0) for fi in frame_index], minlength=3)
    return (f"{counts[1]} with boxes shorter than keypoints.min_box_height={min_height:g} px, "
            f"{counts[2]} with boxes outside every image or from an unknown camera, "
            f"{counts[0]} with no camera box")


def overlay_frames(frames: list[int], count: int) -> list[int]:
    """`count` frame indices spread evenly over `frames` (sorted)."""
    if count <= 0 or not frames:
        return []
    picks = np.unique(np.round(np.linspace(0, len(frames) - 1, min(count, len(frames)))).astype(int))
    return [frames[i] for i in picks]


@dataclass
class Gathered:
    """What the camera images gave: crops and model pixels of the good frames (in `choices`
    order), overlay backgrounds, and per bad frame (index into `choices`) its problem."""

    crops: list[Crop]
    pixels: np.ndarray
    backgrounds: dict[int, tuple[np.ndarray, np.ndarray]]
    good: list[int]
    bad: dict[int, tuple[str, str]]  # choice index -> (problem, detail)


def gather_crops(
    reader: SegmentReader, choices: list[FrameChoice], est: KeypointEstimator, margin: float, overlay_at: set[int],
    sizes: dict[int, tuple[int, int]],
) -> Gathered:
    """Stream camera images once, checking each needed one (`decode_checked` against the camera
    calibration's `sizes`) and cutting the chosen crops (and overlay backgrounds)."""
    wanted = {(c.timestamp_micros, c.camera_name): k for k, c in enumerate(choices)}
    w, h = est.model.input_size
    pixels = np.zeros((len(choices), h, w, 3), np.uint8)
    crops: dict[int, Crop] = {}
    backgrounds: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    bad: dict[int, tuple[str, str]] = {}
    for ts, rows in reader.iter_frames("camera_image", columns=[CAMERA, IMAGE_COLUMN]):
        cams = rows.column(CAMERA).to_numpy()
        for r, cam in enumerate(cams):
            k = wanted.get((ts, int(cam)))
            if k is None or k in crops:
                continue
            decoded = decode_checked(rows.column(IMAGE_COLUMN)[r].as_py(), sizes.get(int(cam)))
            if decoded.image is None:
                bad[k] = (decoded.problem or "undecodable", decoded.detail)
                continue
            bad.pop(k, None)
            crop, px = est.crop(decoded.image, choices[k].box, margin)
            crops[k], pixels[k] = crop, px
            if choices[k].frame_index in overlay_at:
                x0, y0, x1, y1 = crop.window()
                backgrounds[k] = crop_view(decoded.image, (x0, y0, x1, y1))
    for k in range(len(choices)):
        if k not in crops and k not in bad:
            bad[k] = ("missing", "no image row")
    good = sorted(crops)
    return Gathered([crops[k] for k in good], pixels[good], backgrounds, good, bad)


def split_gathered(g: Gathered, n: int) -> tuple[Gathered, Gathered]:
    """`g` of choices [first n | the rest] as two Gathered, each indexed into its own part."""
    first = [i for i, k in enumerate(g.good) if k < n]
    rest = [i for i, k in enumerate(g.good) if k >= n]
    a = Gathered([g.crops[i] for i in first], g.pixels[first], {k: v for k, v in g.backgrounds.items() if k < n},
                 [g.good[i] for i in first], {k: v for k, v in g.bad.items() if k < n})
    b = Gathered([g.crops[i] for i in rest], g.pixels[rest], {}, [g.good[i] - n for i in rest],
                 {k - n: v for k, v in g.bad.items() if k >= n})
    return a, b


def check_good_frames(gathered: Gathered, choices: list[FrameChoice], where: str, ped: str, min_share: float) -> dict[str, int]:
    """Log every skipped frame; the counts per problem, or InputError naming the pedestrian when
    fewer than `min_share` of its frames with a box (and never none) have a good image."""
    counts = problem_counts({})
    for k, (problem, detail) in sorted(gathered.bad.items()):
        counts[problem] += 1
        c = choices[k]
        log.warning("%s: pedestrian %s: frame %d (%s=%d, camera %s) skipped: %s: %s", where, ped, c.frame_index,
                    TIMESTAMP, c.timestamp_micros, CAMERA_NAMES.get(c.camera_name, c.camera_name), problem, detail)
    good, total = len(gathered.good), len(choices)
    if good == 0 or good < min_share * total:
        k, (problem, detail) = min(gathered.bad.items())
        c = choices[k]
        raise InputError(
            f"{where}: pedestrian {ped}: only {good} of {total} camera frames have a good image "
            f"(bad: {format_counts(counts)}; first at {TIMESTAMP}={c.timestamp_micros}, camera "
            f"{CAMERA_NAMES.get(c.camera_name, c.camera_name)}: {detail}), fewer than "
            f"keypoints.min_good_share={min_share:g}; left out of keypoints and later stages")
    return counts


def resolve_left_right(kp: Keypoints, est: KeypointEstimator, choices: list[FrameChoice], track: dict[str, np.ndarray],
                       cameras: dict[int, dict], world_from_vehicle: dict[int, np.ndarray]) -> tuple[Keypoints, np.ndarray]:
    """Keypoints with left/right relabelled where the box heading says the model swapped them,
    and [N] bool: which frames were swapped (facing.py)."""
    names = est.model.landmark_names
    mirror = mirror_index(names)
    by_frame = {int(fi): k for k, fi in enumerate(track["frame_index"])}
    lm_uv, lm_conf = kp.landmarks_uv.copy(), kp.landmarks_conf.copy()
    lm_xyz = None if kp.landmarks3d is None else kp.landmarks3d.copy()
    swapped = np.zeros(len(choices), bool)
    for k, c in enumerate(choices):
        r = by_frame.get(c.frame_index)
        if r is None or c.frame_index not in world_from_vehicle or not np.isfinite(track["heading"][r]):
            continue
        cam = cameras[c.camera_name]
        centre = np.array([track["center_x"][r], track["center_y"][r], track["center_z"][r]], float)
        expected = expected_left_offset(centre, float(track["heading"][r]), world_from_vehicle[c.frame_index],
                                        np.asarray(cam["vehicle_from_camera"], float), np.asarray(cam["intrinsic_vector"], float))
        detected = detected_left_offset(lm_uv[k], lm_conf[k], names)
        if needs_swap(expected, detected, float(c.box[2] - c.box[0])):
            swapped[k] = True
            lm_uv[k], lm_conf[k], x = swap_left_right(lm_uv[k], lm_conf[k], None if lm_xyz is None else lm_xyz[k], mirror)
            if lm_xyz is not None:
                lm_xyz[k] = x
    m = est.mapping
    fixed = Keypoints(
        uv=m.positions(lm_uv), conf=m.confidences(lm_conf), landmarks_uv=lm_uv, landmarks_conf=lm_conf,
        landmarks3d=lm_xyz, joints3d=None if lm_xyz is None else m.positions(lm_xyz), crops=kp.crops,
    )
    return fixed, swapped


def outside_image_unseen(kp: Keypoints, sizes: list[tuple[int, int]]) -> Keypoints:
    """Confidence 0 for joints and landmarks that fall outside their image: the model only
    guessed them from the black padding of the crop."""
    if not sizes:
        return kp
    wh = np.array(sizes, float)[:, None, :]  # [N, 1, 2]

    def inside(uv: np.ndarray) -> np.ndarray:
        return ((uv >= 0) & (uv < wh)).all(-1)

    return replace(kp, conf=np.where(inside(kp.uv), kp.conf, 0.0),
                   landmarks_conf=np.where(inside(kp.landmarks_uv), kp.landmarks_conf, 0.0))


def _pedestrian_rows(table, ped: str) -> dict[str, np.ndarray]:
    rows = table.filter(pc.equal(table.column("laser_object_id"), ped))
    return {name: rows.column(name).to_numpy(zero_copy_only=False) for name in rows.column_names}


@dataclass
class Inputs:
    """What the keypoints of one pedestrian are computed from (ingest's artefacts)."""

    cameras: list[dict]  # CAMERAS' "cameras"
    tracks: dict[str, np.ndarray]  # the pedestrian's TRACKS rows
    boxes: dict[str, np.ndarray]  # the pedestrian's BOXES2D rows
    world_from_vehicle: dict[int, np.ndarray] | None  # frame -> ego pose (for left_right: box_heading)
    tracks_path: str  # for messages
    boxes_path: str


def read_inputs(ctx: StageContext, ped: str, cfg: KeypointsSettings) -> Inputs:
    cameras = read_json(ctx.path(CAMERAS))
    tracks = _pedestrian_rows(read_parquet(ctx.path(TRACKS)), ped)
    if len(tracks.get("frame_index", [])) == 0:
        raise InputError(f"{ctx.path(TRACKS)}: no rows for laser_object_id '{ped}'")
    boxes = _pedestrian_rows(read_parquet(ctx.path(BOXES2D)), ped)
    wfv = None
    if cfg.left_right == "box_heading":
        ego = read_parquet(ctx.path(EGO_POSES), ["frame_index", "world_from_vehicle"])
        wfv = {int(fi): np.asarray(mtx, float).reshape(4, 4) for fi, mtx in
               zip(ego.column("frame_index").to_pylist(), ego.column("world_from_vehicle").to_pylist())}
    return Inputs(cameras["cameras"], tracks, boxes, wfv, str(ctx.path(TRACKS)), str(ctx.path(BOXES2D)))


@dataclass
class Estimated:
    """The pedestrian's keypoint arrays, the metadata fields they give, and the overlay pictures."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, object]
    overlays: dict[int, np.ndarray]  # log frame index -> picture


@dataclass
class Frames:
    """The pedestrian's track frames and, for those with a usable box, the camera chosen."""

    frame_index: np.ndarray  # [F] int64, sorted
    timestamps: np.ndarray  # [F] int64
    choices: list[FrameChoice]
    overlay_at: set[int]  # log frames that get an overlay picture
    extra: list[FrameChoice] = field(default_factory=list)  # keypoints.cameras=all: the other usable views


def choose_frames(inputs: Inputs, cfg: KeypointsSettings, ped: str) -> Frames:
    """The camera and box of every track frame with a usable box, or InputError saying why none is."""
    sizes = _sizes(inputs.cameras)
    tracks, boxes = inputs.tracks, inputs.boxes
    order = np.argsort(tracks["frame_index"], kind="stable")
    frame_index = tracks["frame_index"][order].astype(np.int64)
    timestamps = tracks["timestamp_micros"][order].astype(np.int64)
    chosen = choose_cameras(boxes, sizes, cfg.min_box_height) if len(boxes.get("frame_index", [])) else {}
    choices = [
        FrameChoice(int(fi), int(ts), *chosen[int(fi)]) for fi, ts in zip(frame_index, timestamps) if int(fi) in chosen
    ]
    if not choices:
        reason = why_never_usable(boxes, frame_index, sizes, cfg.min_box_height)
        raise InputError(f"{inputs.boxes_path}: pedestrian {ped}: no usable camera frame in "
                         f"{len(frame_index)} track frames ({reason}); left out of keypoints and later stages")
    extra: list[FrameChoice] = []
    if cfg.cameras == "all":
        others = other_views(boxes, sizes, cfg.min_box_height, cfg.min_view_share, chosen)
        extra = [FrameChoice(int(fi), int(ts), cam, box) for fi, ts in zip(frame_index, timestamps)
                 for cam, box in others.get(int(fi), [])]
    return Frames(frame_index, timestamps, choices, set(overlay_frames([c.frame_index for c in choices], cfg.overlays)),
                  extra)


def _sizes(cameras: list[dict]) -> dict[int, tuple[int, int]]:
    return {int(c["camera_name"]): (int(c["width"]), int(c["height"])) for c in cameras}


def estimate(inputs: Inputs, frames: Frames, est: KeypointEstimator, reader: SegmentReader, cfg: KeypointsSettings,
             segment: str, ped: str) -> Estimated:
    """Run the model on the chosen crops (images streamed from `reader`), fix left/right and
    unseen joints, and lay the results out per track frame."""
    sizes = _sizes(inputs.cameras)
    tracks = inputs.tracks
    frame_index, timestamps, choices, overlay_at = frames.frame_index, frames.timestamps, frames.choices, frames.overlay_at
    gathered, gathered_extra = split_gathered(
        gather_crops(reader, choices + frames.extra, est, cfg.margin, overlay_at, sizes), len(choices))
    image_problems = check_good_frames(gathered, choices, str(reader.path("camera_image")), ped, cfg.min_good_share)
    frames_with_box = len(choices)
    backgrounds = {gathered.good.index(k): bg for k, bg in gathered.backgrounds.items()}
    choices = [choices[k] for k in gathered.good]  # the bad frames are skipped: camera -1, like unseen ones
    kp = est.run_crops(gathered.crops, gathered.pixels)
    swapped = np.zeros(len(choices), bool)
    if cfg.left_right == "box_heading" and choices:
        assert inputs.world_from_vehicle is not None
        cams = {int(c["camera_name"]): c for c in inputs.cameras}
        kp, swapped = resolve_left_right(kp, est, choices, tracks, cams, inputs.world_from_vehicle)
    kp = outside_image_unseen(kp, [sizes[c.camera_name] for c in choices])
    log.info("keypoints %s/%s: %d of %d frames seen (%d skipped for bad images: %s)", segment, ped, len(choices),
             len(frame_index), frames_with_box - len(choices), format_counts(image_problems))
    F, J, L = len(frame_index), SKELETON.num_joints, len(est.model.landmark_names)
    slot = {fi: k for k, fi in enumerate(frame_index.tolist())}
    rows = np.array([slot[c.frame_index] for c in choices], dtype=int)
    arrays: dict[str, np.ndarray] = {
        "frame_index": frame_index.astype(np.int32),
        "timestamp_micros": timestamps,
        "camera": np.full(F, -1, np.int8),
        "uv": np.full((F, J, 2), np.nan, np.float32),
        "conf": np.zeros((F, J), np.float32),
        "box": np.full((F, 4), np.nan, np.float32),
        "landmarks_uv": np.full((F, L, 2), np.nan, np.float32),
        "landmarks_conf": np.zeros((F, L), np.float32),
    }
    if choices:
        arrays["camera"][rows] = [c.camera_name for c in choices]
        arrays["uv"][rows] = kp.uv
        arrays["conf"][rows] = np.clip(kp.conf, 0.0, 1.0)
        arrays["box"][rows] = np.stack([c.box for c in choices])
        arrays["landmarks_uv"][rows] = kp.landmarks_uv
        arrays["landmarks_conf"][rows] = kp.landmarks_conf
    if est.model.has_3d:
        arrays["landmarks3d"] = np.full((F, L, 3), np.nan, np.float32)
        arrays["joints3d"] = np.full((F, J, 3), np.nan, np.float32)
        if choices and kp.landmarks3d is not None and kp.joints3d is not None:
            arrays["landmarks3d"][rows] = kp.landmarks3d
            arrays["joints3d"][rows] = kp.joints3d
    meta = {
        "rate_hz": 10.0,
        "joint_names": list(SKELETON.names),
        "landmark_names": list(est.model.landmark_names),
        "camera_names": {str(k): v for k, v in CAMERA_NAMES.items()},
        "model": {"kind": cfg.model.kind, "path": cfg.model.path, "sha256": cfg.model.sha256,
                  "input_size": list(cfg.model.input_size)},
        "landmarks3d_frame": "model (BlazePose: hip-centred metres, x image right, y image down, z away from the camera)"
        if "landmarks3d" in arrays else None,
        "frames_seen": len(choices),
        "frames_with_box": frames_with_box,
        "frames_bad_image": image_problems,
        "left_right": cfg.left_right,
        "frames_left_right_swapped": int(swapped.sum()),
        "frames": F,
    }
    if cfg.cameras == "all":
        extra = [frames.extra[k] for k in gathered_extra.good]
        kp_extra = est.run_crops(gathered_extra.crops, gathered_extra.pixels) if extra else None
        if kp_extra is not None and cfg.left_right == "box_heading":
            assert inputs.world_from_vehicle is not None
            cams = {int(c["camera_name"]): c for c in inputs.cameras}
            kp_extra, _ = resolve_left_right(kp_extra, est, extra, tracks, cams, inputs.world_from_vehicle)
        if kp_extra is not None:
            kp_extra = outside_image_unseen(kp_extra, [sizes[c.camera_name] for c in extra])
        arrays.update(view_arrays(rows, choices, kp, extra, kp_extra, slot))
        meta["cameras"] = "all"
        meta["views"] = int(len(arrays["view_row"]))
        meta["views_bad_image"] = len(gathered_extra.bad)
    overlays = {}
    for k, (bg, offset) in sorted(backgrounds.items()):
        big, f = enlarged(bg)
        overlays[choices[k].frame_index] = draw_skeleton(big, f * (kp.uv[k] - offset), kp.conf[k],
                                                         f * (choices[k].box - np.tile(offset, 2)))
    return Estimated(arrays, meta, overlays)


def view_arrays(rows: np.ndarray, best: list[FrameChoice], kp: Keypoints, extra: list[FrameChoice],
                kp_extra: Keypoints | None, slot: dict[int, int]) -> dict[str, np.ndarray]:
    """The per-view arrays (V = every good view, the best ones included), ordered by frame row, then
    camera: view_row [V] into the F frames, view_camera, view_best, view_uv, view_conf, view_box
    and, with a 3D model, view_joints3d (the model's frame of that view's crop)."""
    parts = [(rows, best, kp, True)]
    if kp_extra is not None and extra:
        parts.append((np.array([slot[c.frame_index] for c in extra], int), extra, kp_extra, False))
    row = np.concatenate([p[0] for p in parts]).astype(np.int32) if best else np.zeros(0, np.int32)
    cam = np.array([c.camera_name for p in parts for c in p[1]], np.int8)
    order = np.lexsort((cam, row)) if len(row) else np.zeros(0, int)

    def cat(get, shape: tuple[int, ...]) -> np.ndarray:
        vals = [get(p[2]) for p in parts if len(p[1])]
        return (np.concatenate(vals) if vals else np.zeros((0, *shape)))[order].astype(np.float32)

    J = SKELETON.num_joints
    out = {
        "view_row": row[order],
        "view_camera": cam[order],
        "view_best": np.concatenate([np.full(len(p[1]), p[3]) for p in parts])[order] if len(row) else np.zeros(0, bool),
        "view_uv": cat(lambda k: k.uv, (J, 2)),
        "view_conf": np.clip(cat(lambda k: k.conf, (J,)), 0.0, 1.0),
        "view_box": (np.concatenate([np.stack([c.box for c in p[1]]) for p in parts if len(p[1])])[order]
                     .astype(np.float32) if len(row) else np.zeros((0, 4), np.float32)),
    }
    if all(p[2].joints3d is not None for p in parts):
        out["view_joints3d"] = cat(lambda k: k.joints3d, (J, 3))
    return out


def run(ctx: StageContext) -> None:
    ped = ctx.pedestrian
    assert ped is not None
    cfg = ctx.settings(KeypointsSettings)
    inputs = read_inputs(ctx, ped, cfg)
    frames = choose_frames(inputs, cfg, ped)
    est = KeypointEstimator.from_settings(cfg, job_threads(ctx.config, "keypoints"))
    result = estimate(inputs, frames, est, SegmentReader(ctx.log_dir, ctx.segment), cfg, ctx.segment, ped)
    meta = {**provenance(ctx.config, ctx.seed), "segment": ctx.segment, "pedestrian": ped, **result.meta}
    validate(meta, META_SCHEMA, str(ctx.path(KEYPOINTS)))
    write_npz(ctx.path(KEYPOINTS), meta=meta, **result.arrays)
    for frame, picture in result.overlays.items():
        write_png(ctx.path(KEYPOINT_OVERLAY, frame=frame), picture)


@dataclass(frozen=True)
class ImageKeypoints:
    """One person's keypoints on one picture (`keypoints_on_image`)."""

    box: np.ndarray  # [4] x0, y0, x1, y1 px: the person box used (the whole image without one)
    keypoints: Keypoints  # one row: uv [1, 24, 2], conf [1, 24], landmarks
    landmark_names: list[str]  # the model's own landmarks, in the order of keypoints.landmarks_*
    overlay: np.ndarray  # RGB uint8: the skeleton drawn on the image


def keypoints_on_image(image: np.ndarray, box: np.ndarray | None, cfg: KeypointsSettings, threads: int) -> ImageKeypoints:
    """The configured model on one RGB image, in a person box (with the stage's margin) or on the
    whole image (no margin): what `pacerplus keypoints IMAGE` runs."""
    margin = cfg.margin if box is not None else 0.0
    box = whole_image_box(image.shape) if box is None else box
    est = KeypointEstimator.from_settings(cfg, threads)
    kp = est.predict(image, box[None], margin)
    return ImageKeypoints(box, kp, list(est.model.landmark_names), draw_skeleton(image, kp.uv[0], kp.conf[0], box))
