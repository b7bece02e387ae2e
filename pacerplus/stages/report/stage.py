"""The report stage: read evaluate's tables and every pedestrian's artefacts -> build the page
and its figures -> write index.html, the PNGs, the videos, the copied tables and report.json.

`build_report` is the compute part (inputs in, the page's files as bytes out); the videos are
planned there (which frames) and rendered frame by frame while written, so one pedestrian's frames
are in memory at a time.
"""

from __future__ import annotations

import io
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.body.skeleton import PART_NAMES, SKELETON
from pacerplus.core.artefacts import provenance, read_json, read_npz, read_parquet, write_bytes, write_json
from pacerplus.core.catalogue import (
    EVAL_CURVES,
    EVAL_SUMMARY,
    EVAL_TABLE_CSV,
    EVAL_TABLE_MD,
    EVAL_TABLE_TEX,
    EVAL_TABLES,
    FRAMES,
    HEIGHTGRID,
    KEYPOINT_OVERLAY,
    KEYPOINTS,
    MASK,
    METRICS,
    REPORT,
    REPORT_CONFIDENCE_PNG,
    REPORT_ERRORS_PNG,
    REPORT_JSON,
    REPORT_MASK_PNG,
    REPORT_TABLE_CSV,
    REPORT_TABLE_MD,
    REPORT_TABLE_TEX,
    REPORT_TERRAIN_PNG,
    REPORT_VIDEO,
    SIM,
    Artefact,
    Mask,
    ground_truth_clip_path,
    ground_truth_terrain_path,
    read_mask,
    read_reference,
    read_reference_conf,
)
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.names import path_component
from pacerplus.core.stage import StageContext
from pacerplus.io.waymo.images import format_counts, problem_counts
from pacerplus.motion.clip import MotionClip
from pacerplus.stages.report import plots
from pacerplus.stages.report.edits import EditedPedestrian, edit_table, read_edits
from pacerplus.stages.report.html import EditSection, PedestrianSection, page
from pacerplus.stages.report.render import (
    BodyRenderer,
    VideoConfig,
    camera_crops,
    encode_mp4,
    held_panels,
    label,
    terrain_window,
)
from pacerplus.stages.report.rerun_export import origin_shift
from pacerplus.stages.report.settings import ReportSettings

FPS = 30.0
SIM_VARIANTS = ("full", "masked")
THUMBNAIL_FORMAT = Path(KEYPOINT_OVERLAY.name).suffix  # thumbnails keep the overlays' format (PNG)
OVERLAY_GLOB = re.sub(r"\{[^}]*\}", "*", KEYPOINT_OVERLAY.name)  # every keypoints overlay of a pedestrian
TABLES = ((EVAL_TABLE_MD, REPORT_TABLE_MD), (EVAL_TABLE_CSV, REPORT_TABLE_CSV), (EVAL_TABLE_TEX, REPORT_TABLE_TEX))

# (metrics.parquet column, header, decimals) of the per-pedestrian breakdown
PED_COLUMNS = (
    ("mpjpe_mm", "MPJPE", 1), ("g_mpjpe_mm", "G-MPJPE", 1), ("pa_mpjpe_mm", "PA-MPJPE", 1), ("accel_mm", "Accel", 2),
    ("fs_mm", "FS", 2), ("fs_touchdown_mm", "FS touchdown", 2), ("fs_stance_mm", "FS stance", 2), ("fs_lift_off_mm", "FS lift-off", 2),
    ("fl_mm", "FL", 2), ("float_mm", "Float", 1), ("flight_share", "Flight share", 2), ("contact_frames", "Frames per stance", 1),
    ("traj_m", "Traj (m)", 3), ("fall_frames", "Fall frames", 0),
)


def video_config(s: ReportSettings) -> VideoConfig:
    return VideoConfig(s.panel_width, s.panel_height, s.max_video_seconds, s.camera_distance, s.crop_margin)


def rel(artefact: Artefact, **fields: str) -> str:
    """`artefact`'s path relative to the report folder (report.json lists these)."""
    return artefact.name.format(**fields)


# -- read ---------------------------------------------------------------------------------------

@dataclass
class VideoInputs:
    """What one side-by-side video shows: the frames (times, reference / sim indices) and camera crops."""

    t: np.ndarray
    ri: np.ndarray
    si: np.ndarray
    crops: list[np.ndarray]
    crop_t: np.ndarray


@dataclass
class PedestrianInputs:
    ped: str
    info: dict[str, Any]  # evaluate.json's entry for the pedestrian
    curves: dict[str, np.ndarray]  # evaluate's curves.npz
    ref: MotionClip
    conf: np.ndarray | None
    mask: Mask | None  # masks' mask.npz (None where the masks stage has not run)
    sims: dict[str, dict[str, np.ndarray]]
    skipped: str  # the keypoints' note on frames skipped for bad images ('' when none)
    thumbnails: list[bytes]
    gt_root_xy: np.ndarray | None  # the log's ground-truth root path in the run's frame
    video: VideoInputs | None = None


@dataclass
class ReportInputs:
    segment: str
    tables: dict[str, Any]  # evaluate's tables.json
    summary: dict[str, Any]  # evaluate's evaluate.json
    records: list[dict[str, Any]]  # evaluate's metrics.parquet rows
    table_files: list[bytes]  # evaluate's table.md / .csv / .tex, in TABLES order
    terrain: HeightGrid | None
    pedestrians: list[PedestrianInputs] = field(default_factory=list)
    edits: list[EditedPedestrian] = field(default_factory=list)  # `pacerplus animate` edits of this run's pedestrians
    edit_notes: list[str] = field(default_factory=list)  # edits that could not be read


def frame_index(t_track: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Indices into a 30 Hz track of the query times (same time base); -1 where outside it."""
    idx = np.round((np.asarray(t_query, float) - float(t_track[0])) * FPS).astype(int)
    return np.where((idx >= 0) & (idx < len(t_track)), idx, -1)


def _thumbnails(ped_dir: Path, count: int, height: int) -> list[bytes]:
    """Evenly chosen keypoint overlays, scaled to `height` px, as PNG bytes."""
    paths = sorted(ped_dir.glob(OVERLAY_GLOB))
    if not paths or count <= 0:
        return []
    pick = [paths[i] for i in np.unique(np.linspace(0, len(paths) - 1, min(count, len(paths))).round().astype(int))]
    out = []
    for p in pick:
        img = cv2.imread(str(p), cv2.IMREAD_COLOR)
        if img is None:
            raise InputError(f"{p}: not a readable PNG")
        scale = height / img.shape[0]
        img = cv2.resize(img, (max(1, int(img.shape[1] * scale)), height), interpolation=cv2.INTER_AREA)
        out.append(cv2.imencode(THUMBNAIL_FORMAT, img)[1].tobytes())
    return out


def _skipped_frames(path: Path) -> str:
    """'Keypoints: 3 of 70 camera frames skipped for bad images (decoder_warning 2, empty 1).', or ''."""
    if not path.exists():
        return ""
    _, meta = read_npz(path)
    bad = meta.get("frames_bad_image") or {}
    n = sum(bad.values())
    if not n:
        return ""
    counts = format_counts(problem_counts(bad))
    return f"Keypoints: {n} of {meta.get('frames_with_box', n)} camera frames skipped for bad images ({counts})."


def _read_sims(seg_dir: Path, ped: str) -> dict[str, dict[str, np.ndarray]]:
    sims = {}
    for variant in SIM_VARIANTS:
        path = SIM.path(seg_dir, ped, variant=variant)
        if path.exists():
            arrays, _ = read_npz(path)
            for key in ("qpos", "joint_pos", "t"):
                if key not in arrays:
                    raise InputError(f"{path}: missing array '{key}'")
            sims[variant] = arrays
    return sims


def _log_times(seg_dir: Path) -> dict[int, float]:
    """timestamp_micros -> t (s) from ingest's frames table (empty when ingest has not run)."""
    path = FRAMES.path(seg_dir)
    if not path.exists():
        return {}
    frames = read_parquet(path, columns=["timestamp_micros", "t"])
    return dict(zip(frames["timestamp_micros"].to_pylist(), frames["t"].to_pylist()))


def _read_video(ctx: StageContext, ped: str, cfg: VideoConfig, t: np.ndarray, ref: MotionClip,
                sim: dict[str, np.ndarray]) -> VideoInputs | None:
    """The scored frames the video shows (at most max_seconds) and the camera crops; None when none."""
    t = t[: max(1, int(cfg.max_seconds * FPS))]
    ri, si = frame_index(ref.times, t), frame_index(sim["t"], t)
    keep = (ri >= 0) & (si >= 0)
    if not keep.any():
        return None
    crops: list[np.ndarray] = []
    crop_t: list[float] = []
    kp_path = ctx.path(KEYPOINTS, ped)
    if kp_path.exists():
        kp, _ = read_npz(kp_path)
        if all(k in kp for k in ("timestamp_micros", "camera", "box")):
            size = (cfg.panel_width, cfg.panel_height)
            by_stamp = camera_crops(ctx.log_dir, ctx.segment, kp["timestamp_micros"], kp["camera"], kp["box"], cfg.crop_margin, size)
            t_of = _log_times(ctx.segment_dir)
            for s, crop in sorted(by_stamp.items()):
                if s in t_of:
                    crops.append(label(crop, "camera"))
                    crop_t.append(t_of[s])
    return VideoInputs(t[keep], ri[keep], si[keep], crops, np.array(crop_t))


def read_inputs(ctx: StageContext, s: ReportSettings) -> ReportInputs:
    seg_dir = ctx.segment_dir
    tables = read_json(ctx.path(EVAL_TABLES))
    for src, _ in TABLES:
        if not ctx.path(src).exists():
            raise InputError(f"{ctx.path(src)}: file not found (run the evaluate stage first)")
    summary = read_json(ctx.path(EVAL_SUMMARY))
    terrain = None
    for path in (HEIGHTGRID.path(seg_dir), ground_truth_terrain_path(ctx.log_dir, ctx.segment)):
        if path.exists():
            terrain = HeightGrid.load(path)
            break
    shift = origin_shift(seg_dir)
    records = read_parquet(ctx.path(METRICS)).to_pylist()
    inputs = ReportInputs(ctx.segment, tables, summary, records, [], terrain)
    for ped, info in sorted(summary["pedestrians"].items()):
        curves, _ = read_npz(ctx.path(EVAL_CURVES, ped))
        ref = read_reference(seg_dir, ped)
        mask = read_mask(seg_dir, ped) if MASK.path(seg_dir, ped).exists() else None
        gt_path = ground_truth_clip_path(ctx.log_dir, ctx.segment, ped)
        gt_xy = MotionClip.load(gt_path).root_pos[:, :2] - shift[:2] if gt_path.exists() else None
        sims = _read_sims(seg_dir, ped)
        p = PedestrianInputs(ped, info, curves, ref, read_reference_conf(seg_dir, ped), mask, sims,
                             _skipped_frames(ctx.path(KEYPOINTS, ped)),
                             _thumbnails(ctx.stage_dir(KEYPOINTS.stage, ped), s.thumbnails, s.thumbnail_height), gt_xy)
        if s.video and "masked" in sims and len(curves["t"]):
            p.video = _read_video(ctx, ped, video_config(s), curves["t"], ref, sims["masked"])
        inputs.pedestrians.append(p)
    inputs.edits, inputs.edit_notes = read_edits(seg_dir)
    inputs.table_files = [ctx.path(src).read_bytes() for src, _ in TABLES]  # read after the rest, as before
    return inputs


# -- compute ------------------------------------------------------------------------------------

def _cell(value: Any, decimals: int) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "n/a"
    return f"{value:.{decimals}f}"


def pedestrian_table(records: list[dict[str, Any]], ped: str) -> dict[str, Any] | None:
    """This pedestrian's whole-body metrics per row (from evaluate/metrics.parquet), as table cells."""
    recs = [r for r in records if r["pedestrian"] == ped and r["joints"] == "all"]
    if not recs:
        return None
    ref = recs[0]
    return {
        "name": "pedestrian",
        "reference": ref["reference"],
        "caption": (f"Pedestrian {ped}: whole body vs {ref['reference']} ({ref['reference_joints']}), "
                    f"{ref['n_frames']} frames at 30 Hz; mm, mm/frame, mm/frame^2, m as in the main table; "
                    "FS touchdown + stance + lift-off = FS (the contact steps by their place in each contact run)."),
        "header": ["Row", *[h for _, h, _ in PED_COLUMNS]],
        "rows": [[r["row"], *[_cell(r.get(c), d) for c, _, d in PED_COLUMNS]] for r in recs],  # n/a where an older evaluate lacks a column
    }


def figure_png(fig: Any, dpi: int = 100) -> bytes:
    """A matplotlib figure as PNG bytes (fixed metadata: byte-identical output), the figure closed."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    plots.close(fig)
    return buf.getvalue()


@dataclass
class VideoJob:
    ped: str
    path: str  # relative to the report folder
    frames: VideoInputs
    ref: MotionClip
    sim: dict[str, np.ndarray]


@dataclass
class ReportResult:
    files: dict[str, bytes]  # relative path -> bytes: the PNGs, the copied tables, index.html
    videos: list[VideoJob]
    assets: list[str]  # report.json `assets`
    downloads: list[str]  # report.json `tables`


def build_report(inputs: ReportInputs, s: ReportSettings, prov: dict[str, Any]) -> ReportResult:
    """The page, its figures (PNG bytes) and the videos to render, from what read_inputs read."""
    files: dict[str, bytes] = {}
    videos: list[VideoJob] = []
    written: list[str] = []
    sections: list[PedestrianSection] = []
    trajectories: dict[str, dict[str, np.ndarray]] = {}
    parts = {p: SKELETON.parts[p] for p in PART_NAMES}
    for p in inputs.pedestrians:
        ped, info, curves, ref = p.ped, p.info, p.curves, p.ref
        folder = path_component(ped)  # the pedestrian's asset-name prefix
        missing = ", ".join(f"{r} ({why})" for r, why in info["missing_rows"].items()) or "none"
        sec = PedestrianSection(ped, f"Reference: {info['reference']} ({info['reference_joints']}); "
                                     f"{info['n_frames']} frames scored at 30 Hz; rows missing: {missing}.")
        ped_table = pedestrian_table(inputs.records, ped)
        if ped_table is not None:
            sec.tables.append(ped_table)

        def figure(caption: str, artefact: Artefact, fig: Any) -> None:
            path = rel(artefact, folder=folder)
            files[path] = figure_png(fig)
            sec.images.append((caption, files[path]))
            written.append(path)

        mask = None
        if p.mask is not None:
            mask = p.mask.mask
            figure("mask heat map", REPORT_MASK_PNG, plots.joints_time_heatmap(
                mask, p.mask.t, SKELETON.names, f"Mask of {ped} (1 = tracked, 0 = infilled)", "RdYlGn", "mask"))
        if p.conf is not None:
            same = mask if mask is not None and mask.shape == p.conf.shape else None
            figure("confidence curves", REPORT_CONFIDENCE_PNG, plots.confidence_curves(p.conf, ref.times, parts, same))
        rows = [k.removesuffix("_g_mpjpe") for k in curves if k.endswith("_g_mpjpe")]
        row_curves = {r: {"g_mpjpe": curves[f"{r}_g_mpjpe"], "mpjpe": curves[f"{r}_mpjpe"]} for r in rows}
        if row_curves and len(curves["t"]):
            figure("error over time", REPORT_ERRORS_PNG, plots.error_curves(curves["t"], row_curves, info["reference"]))
        if p.skipped:
            sec.notes.append(p.skipped)
        sec.thumbnails = p.thumbnails
        if not sec.thumbnails:
            sec.notes.append(f"No keypoint overlays ({KEYPOINTS.stage}/<ped>/{OVERLAY_GLOB}) were found.")
        traj = {"kinematic": ref.root_pos[:, :2]}
        traj.update({f"physics_{v}": np.asarray(sim["joint_pos"])[:, 0, :2] for v, sim in p.sims.items()})
        if p.gt_root_xy is not None:
            traj["ground_truth"] = p.gt_root_xy
        trajectories[ped] = traj
        if s.video:
            if "masked" in p.sims and len(curves["t"]):
                if p.video is not None:
                    sec.video = rel(REPORT_VIDEO, folder=folder)
                    videos.append(VideoJob(ped, sec.video, p.video, ref, p.sims["masked"]))
                    written.append(sec.video)
            else:
                sec.notes.append(f"No video: no {SIM.stage}/<ped>/{SIM.name.format(variant='masked')}.")
        sec.notes += [f"Edited with pacerplus animate: {e.edit} (as {e.entry['id']}); see Edits below."
                      for e in inputs.edits if e.pedestrian == ped]
        sections.append(sec)
    edits = []
    for e in inputs.edits:
        sec_e = EditSection(f"edit-{e.edit}-{e.entry['folder']}", f"Pedestrian {e.pedestrian}, edited as {e.entry['id']} "
                            f"(edit {e.edit})", edit_table(e), None)
        if e.video is not None:
            files[e.asset] = e.video
            sec_e.video = e.asset
            written.append(e.asset)
        else:
            sec_e.notes.append("No video: the edit was made without one (--no-video).")
        edits.append(sec_e)
    terrain_png = None
    if inputs.terrain is not None:
        terrain_png = files[rel(REPORT_TERRAIN_PNG)] = figure_png(plots.terrain_map(inputs.terrain, trajectories))
        written.append(rel(REPORT_TERRAIN_PNG))
    meta_line = (f"Segment {inputs.segment}; {len(sections)} pedestrian(s); terrain: {inputs.summary['terrain']}; "
                 f"pacerplus {prov['software_version']}, config {prov['config_hash']}, seed {prov['seed']}.")
    downloads = []
    for (_, dst), data in zip(TABLES, inputs.table_files):
        files[rel(dst)] = data
        downloads.append(rel(dst))
    tables = inputs.tables
    files[rel(REPORT)] = page(tables["title"], meta_line, tables["tables"], terrain_png, sections, downloads,
                              tables.get("notes"), edits, inputs.edit_notes).encode()
    return ReportResult(files, videos, sorted(written), downloads)


def video_frames(job: VideoJob, cfg: VideoConfig, terrain: HeightGrid | None) -> list[np.ndarray]:
    """Camera crop | reference | simulation, one image per frame of `job`."""
    v, ref, sim = job.frames, job.ref, job.sim
    blank = label(np.full((cfg.panel_height, cfg.panel_width, 3), 40, np.uint8), "no camera crop")
    cam_panels = held_panels(v.t, v.crop_t, v.crops, blank) if v.crops else [blank] * len(v.t)
    if terrain is not None:
        terrain = terrain_window(terrain, np.concatenate([ref.root_pos[v.ri, :2], sim["qpos"][v.si, :2]]), 4.0, 80)
    body = BodyRenderer(terrain, cfg.panel_width, cfg.panel_height, cfg.camera_distance)
    try:
        frames = []
        for k in range(len(v.t)):
            q_ref = qpos_from_frame(ref.root_pos[v.ri[k]], ref.local_quat[v.ri[k]])
            frames.append(np.concatenate([
                cam_panels[k],
                label(body.render(q_ref), "reference"),
                label(body.render(np.asarray(sim["qpos"][v.si[k]], float)), "simulation"),
            ], axis=1))
    finally:
        body.close()
    return frames


# -- write --------------------------------------------------------------------------------------

def write_report(ctx: StageContext, result: ReportResult, s: ReportSettings, terrain: HeightGrid | None,
                 prov: dict[str, Any]) -> None:
    for path, data in result.files.items():
        if path != rel(REPORT):
            write_bytes(ctx.out_dir / path, data)
    for job in result.videos:  # one pedestrian's frames in memory at a time
        encode_mp4(ctx.out_dir / job.path, video_frames(job, video_config(s), terrain), FPS)
    write_bytes(ctx.path(REPORT), result.files[rel(REPORT)])
    write_json(ctx.path(REPORT_JSON), {**prov, "segment": ctx.segment, "index": rel(REPORT), "assets": result.assets,
                                       "tables": result.downloads}, schema=REPORT_JSON.schema)


def run(ctx: StageContext) -> None:
    s = ctx.settings(ReportSettings)
    inputs = read_inputs(ctx, s)
    prov = provenance(ctx.config, ctx.seed)
    write_report(ctx, build_report(inputs, s, prov), s, inputs.terrain, prov)
