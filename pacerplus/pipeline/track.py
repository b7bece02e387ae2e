"""`pacerplus track`: one motion file simulated on the humanoid, with no log and no run folder.

The input (any file `motion convert` reads) is already retargeted onto the skeleton by its loader
(BVH: the root path scaled by the humanoid's leg over the file's); `retarget_report` says what the
file's bones were and what was applied, and `grounded` moves the reference by a constant height so
its feet stand on the terrain. The simulate stage then runs it as a pedestrian's reference
(`run_variant`: variant `full` without a mask, `masked` with one, hidden joints infilled by its
prior) and writes SIM (`write_sim`); the evaluate stage scores the simulation against the
reference (`score_pedestrian`, the input as ground truth); the video is motion.render's
side-by-side pieces. docs/track.md.
"""

from __future__ import annotations

import re
import time
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.body.feet import foot_points_and_ground
from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.body.skeleton import SKELETON, body_parts
from pacerplus.core.artefacts import json_safe, provenance, write_json
from pacerplus.core.catalogue import TRACK_BVH, TRACK_METRICS, TRACK_METRICS_SCHEMA, TRACK_SIM, TRACK_VIDEO, read_sim_motion
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError, UsageError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.resources import job_threads
from pacerplus.core.settings import RunSettings, from_section
from pacerplus.motion.clip import MotionClip

FPS = 30.0
FLAT_GRID = HeightGrid.flat((0.0, 0.0), 1.0, 0.5)  # flat ground z = 0 for the foot metrics (height_at clamps: any extent)
SPEC_ITEM = re.compile(r"^\s*(?P<part>[A-Za-z_]+)\s*@\s*(?:(?P<none>none)|(?P<a>[0-9.]+)\s*-\s*(?P<b>[0-9.]+))\s*$")
LINE_FIELDS = ("mpjpe_mm", "g_mpjpe_mm", "fs_mm", "fl_mm", "accel_mm")


@dataclass(frozen=True)
class TrackOptions:
    terrain: Path | None = None  # HeightGrid .npz (None: flat ground at z = 0)
    mask: str | None = None  # SPEC (parse_mask_spec); None: every joint trusted, variant full
    controller: str | None = None  # simulate.controller override
    config: Path | None = None  # user config merged over the defaults
    force: bool = False  # write into a non-empty DIR
    video: bool = True  # render the side-by-side MP4
    name_map: str | None = None  # BVH input: load_bvh's name_map (None: detected)
    bvh_scale: str | None = None  # BVH input: load_bvh's scale, a unit name or metres per unit (None: detected)
    bvh_up: str | None = None  # BVH input: load_bvh's up axis (None or 'auto': detected)


@dataclass(frozen=True)
class TrackResult:
    out_dir: Path
    files: dict[str, Path]  # sim, metrics, video, bvh
    metrics: dict[str, Any]  # metrics.json
    line: str  # the one printed line


# -- mask ------------------------------------------------------------------------------------------

def parse_mask_spec(spec: str, times: np.ndarray) -> np.ndarray:
    """[T, 24] bool from `PART@A-B[,PART@A-B...]`: each named part (a preset of `body_parts(limbs=True)`
    or a joint name) is trusted only within its windows (seconds from the first frame, ends included;
    `PART@none`: never); the joints no item names stay trusted throughout."""
    parts = body_parts(limbs=True)
    known = {**parts, **{n: (n,) for n in SKELETON.names}}
    t_rel = np.asarray(times, float) - float(times[0])
    windows: dict[int, np.ndarray] = {}
    items = spec.split(",")
    if not spec.strip():
        raise UsageError("--mask: empty spec (expected PART@A-B[,PART@A-B...], e.g. legs@2-5,right_arm@0-10)")
    for item in items:
        m = SPEC_ITEM.match(item)
        if m is None:
            raise UsageError(f"--mask: item {item.strip()!r} is not PART@A-B or PART@none (A, B: seconds), e.g. legs@2-5")
        part = m["part"]
        if part not in known:
            raise UsageError(f"--mask: unknown part {part!r}; expected one of {', '.join(parts)} or a joint name")
        on = np.zeros(len(t_rel), bool)
        if m["none"] is None:
            try:
                a, b = float(m["a"]), float(m["b"])
            except ValueError:
                raise UsageError(f"--mask: item {item.strip()!r}: the window's ends are not numbers") from None
            if b < a:
                raise UsageError(f"--mask: item {item.strip()!r}: the window ends ({b:g} s) before it starts ({a:g} s)")
            on = (t_rel >= a - 1e-9) & (t_rel <= b + 1e-9)
        for j in SKELETON.indices(list(known[part])):
            windows[j] = windows.get(j, np.zeros(len(t_rel), bool)) | on
    mask = np.ones((len(t_rel), SKELETON.num_joints), bool)
    for j, on in windows.items():
        mask[:, j] = on
    return mask


# -- retargeting -------------------------------------------------------------------------------------

def retarget_report(path: Path, clip: MotionClip) -> dict[str, Any]:
    """What the loader did to fit the file to the humanoid, from its meta. BVH: the file's bone lengths
    (m in the file's unit, by our child joint, from its nearest mapped ancestor), the same x `fit`
    (the humanoid's body over the file's) beside the humanoid's, and `scale`: the root path's metres
    per file unit (unit x fit). The other formats hold rotations only (no skeleton of their own)."""
    meta = clip.meta
    if "bvh_scale" not in meta:
        suffix = path.suffix.lower()
        what = "DeepMimic humanoid3d rotations" if suffix in (".txt", ".json") else "rotations on a fixed skeleton (SMPL mean shape or ours)"
        return {"format": suffix.lstrip("."), "scale": 1.0, "fit": 1.0, "unit": "m", "bones": {},
                "note": f"no bone lengths in the file ({what}): the rotations drive the humanoid's own bones"}
    lengths = meta.get("bvh_bone_lengths_m") or {}
    unit_m, scale = float(meta["bvh_unit_m"]), float(meta["bvh_scale"])
    fit = scale / unit_m
    rest = SKELETON.rest_positions()
    bones = {}
    for name, length in lengths.items():
        j = SKELETON.index(name)
        a = int(SKELETON.parents[j])
        while a > 0 and SKELETON.names[a] not in lengths:
            a = int(SKELETON.parents[a])
        bones[name] = {"from": SKELETON.names[a], "file_m": round(float(length), 4), "scaled_m": round(float(length) * fit, 4),
                       "humanoid_m": round(float(np.linalg.norm(rest[j] - rest[a])), 4)}
    return {"format": "bvh", "scale": scale, "fit": fit, "unit": meta["bvh_unit"], "unit_m": unit_m, "leg_m": meta.get("bvh_leg_m"),
            "map": meta.get("bvh_map"), "dropped": meta.get("bvh_dropped", []), "filled": meta.get("bvh_filled", []), "bones": bones,
            "note": "rotations retargeted onto the humanoid's bones; the root path scaled by `scale` (unit x fit)"}


def grounded(clip: MotionClip, terrain: HeightGrid | None) -> tuple[MotionClip, float]:
    """The clip moved up or down by the one offset (m) that puts its lowest foot point on the terrain on
    the median frame (a walk: the stance foot down), and that offset."""
    pos, rot = clip.fk()
    pts, ground = foot_points_and_ground(pos, rot, (terrain or FLAT_GRID).height_at)
    offset = -float(np.median((pts[..., 2] - ground).min(axis=1)))
    root = clip.root_pos.copy()
    root[:, 2] += offset
    return MotionClip(root, clip.local_quat, fps=clip.fps, t0=clip.t0, meta=dict(clip.meta)), offset


# -- the run -----------------------------------------------------------------------------------------

def check_out_dir(out: Path, force: bool, command: str = "track") -> None:
    """Refuse a non-empty DIR (unless `force`) or one that is a file, before any work."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not force:
        raise InputError(f"{out}: folder is not empty (pass --force to overwrite what {command} writes there)")


def read_motion(path: Path, name_map: str | None = None, bvh_scale: str | None = None, bvh_up: str | None = None) -> MotionClip:
    """`motion convert`'s reader at 30 Hz (BVH options as its); any unreadable file is one InputError line."""
    from pacerplus.pipeline.commands.motion import read_any

    try:
        clip = read_any(path, fps=FPS, name_map=name_map, bvh_scale=bvh_scale, bvh_up=bvh_up)
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a readable motion file ({type(exc).__name__}: {exc})") from None
    if clip.num_frames < 2:
        raise InputError(f"{path}: {clip.num_frames} frame(s) at 30 Hz: too short to simulate")
    if not (np.isfinite(clip.root_pos).all() and np.isfinite(clip.local_quat).all()):
        raise InputError(f"{path}: the motion holds non-finite values")
    return clip


def _video_frames(ref: MotionClip, qpos: np.ndarray, terrain: HeightGrid | None, width: int, height: int,
                  distance: float, max_frames: int) -> Iterator[np.ndarray]:
    from pacerplus.motion.render import BodyRenderer, label, terrain_window

    n = min(ref.num_frames, len(qpos), max_frames)
    if terrain is not None:
        terrain = terrain_window(terrain, np.concatenate([ref.root_pos[:n, :2], qpos[:n, :2]]), 4.0, 80)
    body = BodyRenderer(terrain, width, height, distance)
    try:
        for k in range(n):
            q_ref = qpos_from_frame(ref.root_pos[k], ref.local_quat[k])
            yield np.concatenate([label(body.render(q_ref), "input"), label(body.render(np.asarray(qpos[k], float)), "simulation")],
                                 axis=1)
    finally:
        body.close()


def metrics_line(name: str, m: dict[str, Any]) -> str:
    """The one printed line: the whole-body metrics against the input, falls and cost."""
    def mm(key: str, digits: int) -> str:
        v = m["all"].get(key)
        return "n/a" if v is None else f"{v:.{digits}f}"

    return (f"{name}: MPJPE {mm('mpjpe_mm', 1)} mm, G-MPJPE {mm('g_mpjpe_mm', 1)} mm, FS {mm('fs_mm', 2)} mm/frame, "
            f"FL {mm('fl_mm', 2)} mm, accel {mm('accel_mm', 2)} mm/frame^2, falls {m['falls']}, "
            f"{m['cpu_s_per_sim_s']:.2f} CPU s per simulated s")


def retarget_line(r: dict[str, Any], offset: float) -> str:
    """The retargeting in one line: unit, fit, the file's leg bones and the ground offset."""
    ground = f"ground offset {1000 * offset:+.1f} mm"
    if not r["bones"]:
        return f"retarget: {r['format']}: {r['note']}; {ground}"
    bones = ", ".join(f"{k} {v['file_m']:.3f} -> {v['humanoid_m']:.3f}" for k, v in r["bones"].items()
                      if k in ("L_Knee", "L_Ankle", "Spine", "L_Elbow"))
    return (f"retarget: bvh, unit {r['unit']} ({r['unit_m']:.4g} m), fit x{r['fit']:.3f} to the humanoid, root scale "
            f"{r['scale']:.4g} m per file unit; file bones (m) -> humanoid: {bones}; {ground}")


@dataclass(frozen=True)
class Simulated:
    """One reference simulated, written and scored (`simulate_and_score`)."""

    res: Any  # the simulate stage's SimResult
    arrays: dict[str, np.ndarray]  # sim.npz's arrays
    settings: dict[str, Any]  # sim.npz's settings metadata
    sim_path: Path
    by_set: dict[str, dict[str, Any]]  # evaluate's metrics by joint set (all, tracked, infilled, ...)
    start_frame: int
    cost: float  # CPU s per simulated s
    wall_s: float


def simulate_and_score(reference: MotionClip, mask: np.ndarray, variant: str, config: dict[str, Any],
                       terrain: HeightGrid | None, name: str, sim_path: Path) -> Simulated:
    """The simulate stage's `run_variant` on `reference` (settings from `config`), SIM written to `sim_path`
    (`write_sim`), scored by evaluate's `score_pedestrian` with the reference as the ground truth on the
    terrain (flat z = 0 without one). Shared by `track` and `animate`; the caller runs the preflight."""
    from pacerplus.stages.evaluate.inputs import PedestrianData, clip_track, read_sim
    from pacerplus.stages.evaluate.scoring import FootContext, score_pedestrian
    from pacerplus.stages.evaluate.settings import EvaluateSettings
    from pacerplus.stages.simulate.settings import SimulateSettings
    from pacerplus.stages.simulate.stage import cpu_per_simulated_second, run_variant, start_frame, write_sim

    s = from_section(SimulateSettings, config["simulate"], "simulate")
    run = from_section(RunSettings, config["run"], "run")
    ev = from_section(EvaluateSettings, config["evaluate"], "evaluate")
    k0 = start_frame(mask)
    wall = time.perf_counter()
    res, arrays, settings = run_variant(reference, mask, variant, s, terrain, run.seed, job_threads(config, "simulate"), k0,
                                        run.contact_height)
    wall = time.perf_counter() - wall
    sim_path = write_sim(sim_path, arrays, settings, config, run.seed, name, reference.t0, terrain)
    data = PedestrianData(name, clip_track(reference), None, None if variant == "full" else mask,
                          {variant: read_sim(sim_path)}, clip_track(reference))
    score = score_pedestrian(data, (f"physics_{variant}",), FootContext(terrain or FLAT_GRID, run.contact_height, ev.fall_height),
                             "ground_truth")
    by_set = {r["joints"]: {k: v for k, v in r.items() if k not in ("pedestrian", "row", "joints", "reference", "reference_joints")}
              for r in score.records}
    return Simulated(res, arrays, settings, sim_path, by_set, k0, cpu_per_simulated_second(res, reference, k0), wall)


def track(motion: Path, out: Path, opts: TrackOptions = TrackOptions()) -> TrackResult:
    """Simulate `motion` on the humanoid and write SIM, the metrics, the video and the BVH into `out`."""
    from pacerplus.motion.bvh import write_bvh
    from pacerplus.stages.report.settings import ReportSettings
    from pacerplus.stages.simulate.budget import check as simulate_preflight
    from pacerplus.stages.simulate.settings import SimulateSettings

    check_out_dir(out, opts.force)
    overrides = {"simulate": {"controller": opts.controller}} if opts.controller else None
    config = load_config(opts.config, overrides)
    if opts.terrain is not None and not opts.terrain.is_file():
        raise InputError(f"{opts.terrain}: terrain file not found (expected flat or a HeightGrid .npz)")
    terrain = HeightGrid.load(opts.terrain) if opts.terrain is not None else None
    raw = read_motion(motion, opts.name_map, opts.bvh_scale, opts.bvh_up)
    retarget = retarget_report(motion, raw)
    reference, offset = grounded(raw, terrain)
    mask = parse_mask_spec(opts.mask, reference.times) if opts.mask else np.ones((reference.num_frames, SKELETON.num_joints), bool)
    variant = "masked" if opts.mask else "full"
    s = from_section(SimulateSettings, config["simulate"], "simulate")
    simulate_preflight(config)  # e.g. the policy's model file: refused before anything is written
    run = from_section(RunSettings, config["run"], "run")
    name = motion.stem
    out.mkdir(parents=True, exist_ok=True)
    sim = simulate_and_score(reference, mask, variant, config, terrain, name, out / TRACK_SIM)
    res = sim.res
    files = {"sim": sim.sim_path}
    metrics = json_safe({
        **provenance(config, run.seed),
        "input": str(motion), "frames": reference.num_frames, "fps": FPS, "duration_s": reference.duration,
        "variant": variant, "controller": s.controller, "terrain": str(opts.terrain) if opts.terrain else "flat",
        "mask": opts.mask, "start_frame": sim.start_frame,
        "retarget": {**retarget, "ground_offset_m": offset},
        "falls": len(res.falls), "fall_events": res.falls, "cpu_s": res.cpu_seconds, "wall_s": sim.wall_s,
        "cpu_s_per_sim_s": sim.cost,
        "reference": "the input, retargeted, scaled and grounded (evaluate's ground_truth reference)",
        **sim.by_set,
    })
    files["metrics"] = write_json(out / TRACK_METRICS, metrics, schema=TRACK_METRICS_SCHEMA)
    files["bvh"] = write_bvh(read_sim_motion(files["sim"]), out / TRACK_BVH)
    if opts.video:
        from pacerplus.motion.render import encode_mp4

        r = from_section(ReportSettings, config["report"], "report")
        frames = _video_frames(reference, sim.arrays["qpos"], terrain, r.panel_width, r.panel_height, r.camera_distance,
                               int(round(r.max_video_seconds * FPS)))
        files["video"] = encode_mp4(out / TRACK_VIDEO, frames, FPS)
    return TrackResult(out, files, metrics, metrics_line(name, metrics) + "\n" + retarget_line(retarget, offset))
