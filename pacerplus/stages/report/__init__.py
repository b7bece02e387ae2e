"""The `report` stage (per segment): one self-contained HTML page of a run's results.

Reads the evaluate stage's `tables.json`, `evaluate.json` and `<ped>/curves.npz`, plus the
pose3d, masks, simulate, keypoints and terrain artefacts (and the log's camera images and
ground truth when present). Writes under RUN/<segment>/report/:
- `index.html`: tables; terrain height map with trajectories; per pedestrian the side-by-side
  video, mask heat map (joints x time), confidence curves, error-over-time plots and keypoint
  overlay thumbnails. Pictures are embedded (data URIs); the page has no script and fetches
  nothing, so it opens from disk anywhere. The video is `assets/<ped>_side_by_side.mp4` beside it.
- `table.md`, `table.csv`, `table.tex`: the evaluate stage's tables, copied beside the page (linked);
- `assets/*.png` (the same figures as files), `assets/<ped>_side_by_side.mp4`;
- `report.json`: provenance and the list of what was written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from pacerplus.core.artefacts import (
    provenance,
    read_json,
    read_npz,
    read_parquet,
    save_figure,
    write_bytes,
    write_json,
)
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component
from pacerplus.io.waymo.images import format_counts, problem_counts
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import PART_NAMES, SKELETON
from pacerplus.core.stage import StageContext
from pacerplus.stages.report import plots
from pacerplus.stages.report.html import PedestrianSection, page
from pacerplus.stages.report.rerun_export import origin_shift
from pacerplus.stages.report.render import (
    BodyRenderer,
    VideoConfig,
    camera_crops,
    encode_mp4,
    held_panels,
    label,
    terrain_window,
)

PER_PEDESTRIAN = False
FPS = 30.0
REPORT_SCHEMA = "artefacts/report.schema.json"
SIM_VARIANTS = ("full", "masked")
TABLE_FILES = ("table.md", "table.csv", "table.tex")


@dataclass(frozen=True)
class ReportConfig:
    video: bool
    video_cfg: VideoConfig
    thumbnails: int
    thumbnail_height: int

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> "ReportConfig":
        r = config["report"]
        return cls(
            bool(r["video"]),
            VideoConfig(int(r["panel_width"]), int(r["panel_height"]), float(r["max_video_seconds"]),
                        float(r["camera_distance"]), float(r["crop_margin"])),
            int(r["thumbnails"]),
            int(r["thumbnail_height"]),
        )


def frame_index(t_track: np.ndarray, t_query: np.ndarray) -> np.ndarray:
    """Indices into a 30 Hz track of the query times (same time base); -1 where outside it."""
    idx = np.round((np.asarray(t_query, float) - float(t_track[0])) * FPS).astype(int)
    return np.where((idx >= 0) & (idx < len(t_track)), idx, -1)


def _figure_png(path: Path, fig: Any) -> bytes:
    save_figure(path, fig)
    plots.close(fig)
    return path.read_bytes()


def _thumbnails(ped_dir: Path, count: int, height: int) -> list[bytes]:
    """Evenly chosen keypoint overlays, scaled to `height` px, as PNG bytes."""
    paths = sorted(ped_dir.glob("overlay_*.png"))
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
        out.append(cv2.imencode(".png", img)[1].tobytes())
    return out


# (metrics.parquet column, header, decimals) of the per-pedestrian breakdown
PED_COLUMNS = (
    ("mpjpe_mm", "MPJPE", 1), ("g_mpjpe_mm", "G-MPJPE", 1), ("pa_mpjpe_mm", "PA-MPJPE", 1), ("accel_mm", "Accel", 2),
    ("fs_mm", "FS", 2), ("fs_touchdown_mm", "FS touchdown", 2), ("fs_stance_mm", "FS stance", 2), ("fs_lift_off_mm", "FS lift-off", 2),
    ("fl_mm", "FL", 2), ("float_mm", "Float", 1), ("flight_share", "Flight share", 2), ("contact_frames", "Frames per stance", 1),
    ("traj_m", "Traj (m)", 3), ("fall_frames", "Fall frames", 0),
)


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


def _read_sims(seg_dir: Path, ped: str) -> dict[str, dict[str, np.ndarray]]:
    sims = {}
    for variant in SIM_VARIANTS:
        path = seg_dir / "simulate" / path_component(ped) / variant / "sim.npz"
        if path.exists():
            arrays, _ = read_npz(path)
            for key in ("qpos", "joint_pos", "t"):
                if key not in arrays:
                    raise InputError(f"{path}: missing array '{key}'")
            sims[variant] = arrays
    return sims


def _video(
    ctx: StageContext, ped: str, cfg: VideoConfig, t: np.ndarray, ref: MotionClip, sim: dict[str, np.ndarray], terrain: HeightGrid | None
) -> Path | None:
    """Render camera crop | reference | simulation for the scored frames (at most max_seconds)."""
    t = t[: max(1, int(cfg.max_seconds * FPS))]
    ri, si = frame_index(ref.times, t), frame_index(sim["t"], t)
    keep = (ri >= 0) & (si >= 0)
    if not keep.any():
        return None
    t, ri, si = t[keep], ri[keep], si[keep]
    size = (cfg.panel_width, cfg.panel_height)
    blank = label(np.full((cfg.panel_height, cfg.panel_width, 3), 40, np.uint8), "no camera crop")
    crops: list[np.ndarray] = []
    crop_t: list[float] = []
    kp_path = ctx.stage_dir("keypoints", ped) / "keypoints.npz"
    if kp_path.exists():
        kp, _ = read_npz(kp_path)
        if all(k in kp for k in ("timestamp_micros", "camera", "box")):
            by_stamp = camera_crops(ctx.log_dir, ctx.segment, kp["timestamp_micros"], kp["camera"], kp["box"], cfg.crop_margin, size)
            t_of = _log_times(ctx)
            for s, crop in sorted(by_stamp.items()):
                if s in t_of:
                    crops.append(label(crop, "camera"))
                    crop_t.append(t_of[s])
    cam_panels = held_panels(t, np.array(crop_t), crops, blank) if crops else [blank] * len(t)
    if terrain is not None:
        terrain = terrain_window(terrain, np.concatenate([ref.root_pos[ri, :2], sim["qpos"][si, :2]]), 4.0, 80)
    body = BodyRenderer(terrain, cfg.panel_width, cfg.panel_height, cfg.camera_distance)
    try:
        frames = []
        for k in range(len(t)):
            q_ref = qpos_from_frame(ref.root_pos[ri[k]], ref.local_quat[ri[k]])
            frames.append(np.concatenate([
                cam_panels[k],
                label(body.render(q_ref), "reference"),
                label(body.render(np.asarray(sim["qpos"][si[k]], float)), "simulation"),
            ], axis=1))
    finally:
        body.close()
    return encode_mp4(ctx.out_dir / "assets" / f"{path_component(ped)}_side_by_side.mp4", frames, FPS)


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


def _log_times(ctx: StageContext) -> dict[int, float]:
    """timestamp_micros -> t (s) from ingest/frames.parquet (empty when ingest has not run)."""
    path = ctx.stage_dir("ingest") / "frames.parquet"
    if not path.exists():
        return {}
    frames = read_parquet(path, columns=["timestamp_micros", "t"])
    return dict(zip(frames["timestamp_micros"].to_pylist(), frames["t"].to_pylist()))


def run(ctx: StageContext) -> None:
    cfg = ReportConfig.from_config(ctx.config)
    seg_dir = ctx.segment_dir
    eval_dir = ctx.stage_dir("evaluate")
    tables = read_json(eval_dir / "tables.json")
    for name in TABLE_FILES:
        if not (eval_dir / name).exists():
            raise InputError(f"{eval_dir / name}: file not found (run the evaluate stage first)")
    summary = read_json(eval_dir / "evaluate.json")
    terrain = None
    for path in (seg_dir / "terrain" / "heightgrid.npz", ctx.log_dir / "ground_truth" / ctx.segment / "terrain.npz"):
        if path.exists():
            terrain = HeightGrid.load(path)
            break
    assets = ctx.out_dir / "assets"
    sections: list[PedestrianSection] = []
    trajectories: dict[str, dict[str, np.ndarray]] = {}
    written: list[str] = []
    parts = {p: SKELETON.parts[p] for p in PART_NAMES}
    shift = origin_shift(seg_dir)
    records = read_parquet(eval_dir / "metrics.parquet").to_pylist()
    for ped, info in sorted(summary["pedestrians"].items()):
        folder = path_component(ped)  # the pedestrian's folder and asset-name prefix
        curves, _ = read_npz(eval_dir / folder / "curves.npz")
        ref_path = ctx.stage_dir("pose3d", ped) / "reference.npz"
        ref = MotionClip.load(ref_path)
        ref_arrays, _ = read_npz(ref_path)
        sims = _read_sims(seg_dir, ped)
        missing = ", ".join(f"{r} ({why})" for r, why in info["missing_rows"].items()) or "none"
        sec = PedestrianSection(ped, f"Reference: {info['reference']} ({info['reference_joints']}); "
                                     f"{info['n_frames']} frames scored at 30 Hz; rows missing: {missing}.")
        ped_table = pedestrian_table(records, ped)
        if ped_table is not None:
            sec.tables.append(ped_table)
        mask = None
        mask_path = ctx.stage_dir("masks", ped) / "mask.npz"
        if mask_path.exists():
            m_arrays, _ = read_npz(mask_path)
            mask = np.asarray(m_arrays["mask"], bool)
            fig = plots.joints_time_heatmap(mask, m_arrays["t"], SKELETON.names, f"Mask of {ped} (1 = tracked, 0 = infilled)", "RdYlGn", "mask")
            sec.images.append(("mask heat map", _figure_png(assets / f"{folder}_mask.png", fig)))
            written.append(f"assets/{folder}_mask.png")
        if "conf" in ref_arrays:
            conf = np.asarray(ref_arrays["conf"], float)
            same = mask if mask is not None and mask.shape == conf.shape else None
            fig = plots.confidence_curves(conf, ref.times, parts, same)
            sec.images.append(("confidence curves", _figure_png(assets / f"{folder}_confidence.png", fig)))
            written.append(f"assets/{folder}_confidence.png")
        rows = [k.removesuffix("_g_mpjpe") for k in curves if k.endswith("_g_mpjpe")]
        row_curves = {r: {"g_mpjpe": curves[f"{r}_g_mpjpe"], "mpjpe": curves[f"{r}_mpjpe"]} for r in rows}
        if row_curves and len(curves["t"]):
            fig = plots.error_curves(curves["t"], row_curves, info["reference"])
            sec.images.append(("error over time", _figure_png(assets / f"{folder}_errors.png", fig)))
            written.append(f"assets/{folder}_errors.png")
        skipped = _skipped_frames(ctx.stage_dir("keypoints", ped) / "keypoints.npz")
        if skipped:
            sec.notes.append(skipped)
        sec.thumbnails = _thumbnails(ctx.stage_dir("keypoints", ped), cfg.thumbnails, cfg.thumbnail_height)
        if not sec.thumbnails:
            sec.notes.append("No keypoint overlays (keypoints/<ped>/overlay_*.png) were found.")
        traj = {"kinematic": ref.root_pos[:, :2]}
        traj.update({f"physics_{v}": np.asarray(s["joint_pos"])[:, 0, :2] for v, s in sims.items()})
        gt_path = ctx.log_dir / "ground_truth" / ctx.segment / "pedestrians" / f"{folder}.npz"
        if gt_path.exists():  # the log's frame -> the run's (ingest's origin shift)
            traj["ground_truth"] = MotionClip.load(gt_path).root_pos[:, :2] - shift[:2]
        trajectories[ped] = traj
        if cfg.video:
            if "masked" in sims and len(curves["t"]):
                video = _video(ctx, ped, cfg.video_cfg, curves["t"], ref, sims["masked"], terrain)
                if video is not None:
                    sec.video = video.relative_to(ctx.out_dir).as_posix()
                    written.append(sec.video)
            else:
                sec.notes.append("No video: no simulate/<ped>/masked/sim.npz.")
        sections.append(sec)
    terrain_png = None
    if terrain is not None:
        terrain_png = _figure_png(assets / "terrain.png", plots.terrain_map(terrain, trajectories))
        written.append("assets/terrain.png")
    prov = provenance(ctx.config, ctx.seed)
    meta_line = (f"Segment {ctx.segment}; {len(sections)} pedestrian(s); terrain: {summary['terrain']}; "
                 f"pacerplus {prov['software_version']}, config {prov['config_hash']}, seed {prov['seed']}.")
    downloads = []
    for name in TABLE_FILES:
        write_bytes(ctx.out_dir / name, (eval_dir / name).read_bytes())
        downloads.append(name)
    html = page(tables["title"], meta_line, tables["tables"], terrain_png, sections, downloads, tables.get("notes"))
    write_bytes(ctx.out_dir / "index.html", html.encode())
    write_json(ctx.out_dir / "report.json", {**prov, "segment": ctx.segment, "index": "index.html", "assets": sorted(written),
                                             "tables": downloads},
               schema=REPORT_SCHEMA)
