"""`pacerplus animate SPEC --out DIR`: each pedestrian's reference (base motion + spliced content) and mask,
simulated by the simulate stage's controller on the scene's terrain (`track.simulate_and_score`), its
exports, the scene video and a metrics summary. Every check runs before DIR is made. docs/animate.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from pacerplus.animate.content import content_mask, splice, window_frames
from pacerplus.animate.scene import Scene, base_motion, load_scene
from pacerplus.animate.spec import AnimateSpec, Content, Pedestrian, load_spec
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import provenance, write_json
# the files a run's edit shares with the report stage (which shows them): the catalogue's names
from pacerplus.core.catalogue import ANIMATE_COMPARE_VIDEO as COMPARE_VIDEO  # per edited run pedestrian: original | edited
from pacerplus.core.catalogue import ANIMATE_FOLDER as RUN_FOLDER  # RUN/<segment>/animate/<spec stem>/: a run's edits
from pacerplus.core.catalogue import ANIMATE_REPORT as REPORT  # a run's pedestrians: original and edited side by side
from pacerplus.core.catalogue import ANIMATE_SPEC as SPEC_COPY  # the spec that was run (the --text one as parsed)
from pacerplus.core.catalogue import ANIMATE_SUMMARY as SUMMARY  # the metrics summary of every pedestrian
from pacerplus.core.config import load_config
from pacerplus.core.names import path_component
from pacerplus.motion.clip import MotionClip

if TYPE_CHECKING:
    from pacerplus.animate.logcam import LogCamera

SUMMARY_SCHEMA = "artefacts/animate_summary.schema.json"  # SUMMARY's schema (data_schemas/)
VIDEO = "scene.mp4"  # every pedestrian in the scene
REFERENCE = "reference.npz"  # per pedestrian: the spliced reference (MotionClip)
SIM = "sim.npz"  # per pedestrian: the simulation (SIM's layout)
EXPORT_VARIANT = "animated"  # the exports' variant name: <id>.animated.bvh / .npz / .glb
EXPORT_FORMATS = ("bvh", "amass", "glb")


@dataclass(frozen=True)
class AnimateOptions:
    controller: str | None = None  # simulate.controller override
    config: Path | None = None  # user config merged over the defaults
    force: bool = False  # write into a non-empty DIR
    video: bool = True


@dataclass(frozen=True)
class Planned:
    """A pedestrian ready to simulate: its spliced reference and mask."""

    ped: Pedestrian
    reference: MotionClip
    mask: np.ndarray  # [T, 24] bool

    @property
    def variant(self) -> str:
        return "full" if self.mask.all() else "masked"


@dataclass(frozen=True)
class AnimateResult:
    out_dir: Path
    files: list[Path]
    summary: dict[str, Any]
    lines: list[str]


def plan(spec: AnimateSpec, scene: Scene) -> list[Planned]:
    """Every pedestrian's reference and mask (reads every content file): all checks, nothing written."""
    out = []
    for i, p in enumerate(spec.pedestrians):
        base, mask = base_motion(p, i, scene, spec)
        times = base.times - base.t0
        out.append(Planned(p, splice(base, p.content), content_mask(mask, times, p.content)))
    return out


def content_error(item: Content, reference: MotionClip, sim_joint_pos: np.ndarray, k0: int) -> dict[str, Any]:
    """Tracking error (mm) of the item's joints inside its window, Pelvis-relative (as MPJPE), frames k0 on."""
    times = reference.times - reference.t0
    frames = window_frames(times, item)
    frames = frames[frames >= k0]
    joints = SKELETON.indices(list(item.joints))
    ref = reference.joint_positions()
    err = None
    if len(frames):
        d = (sim_joint_pos[frames][:, joints] - sim_joint_pos[frames][:, :1]) - (ref[frames][:, joints] - ref[frames][:, :1])
        err = float(1000 * np.linalg.norm(d, axis=-1).mean())
    return {"motion": item.motion, "parts": item.parts, "joints": list(item.joints), "start": item.start, "end": item.end,
            "blend": item.blend, "loop": item.loop, "frames": int(len(frames)), "tracking_error_mm": err}


def trajectory_error(reference: MotionClip, qpos: np.ndarray, k0: int) -> float:
    """Mean horizontal distance (m) of the simulated pelvis from the reference's, frames k0 on."""
    return float(np.linalg.norm(qpos[k0:, :2] - reference.root_pos[k0:, :2], axis=1).mean())


def ped_line(m: dict[str, Any]) -> str:
    items = "; ".join(f"{c['motion']} on {c['parts']} {c['start']:g}-{c['end']:g} s: "
                      + ("n/a" if c["tracking_error_mm"] is None else f"{c['tracking_error_mm']:.0f} mm") for c in m["content"])
    return (f"{m['id']}: falls {m['falls']}, trajectory error {m['trajectory_error_m']:.3f} m"
            + (f", content {items}" if items else "") + f", {m['cpu_s_per_sim_s']:.2f} CPU s per simulated s")


def output_dir(spec: AnimateSpec, scene: Scene, out: Path | None, force: bool) -> Path:
    """`out`, checked; without it (a run's scene only) RUN/<segment>/animate/<spec stem>, which must not exist."""
    from pacerplus.core.errors import InputError, UsageError
    from pacerplus.pipeline.track import check_out_dir

    if out is not None:
        check_out_dir(out, force, "animate")
        return out
    if scene.segment_dir is None:
        raise UsageError("--out DIR is needed unless the scene is a run's segment (scene: {run: {dir: RUN}})")
    out = scene.segment_dir / RUN_FOLDER / path_component(spec.file.stem, "spec name")
    if out.exists():
        raise InputError(f"{out}: exists; animate never overwrites a run's files (remove it or give --out DIR)")
    return out


def original(scene: Scene, pl: Planned, k0: int) -> dict[str, Any] | None:
    """The run's own simulation of a `from:` pedestrian against the edited reference: falls, trajectory
    error, the content joints' error (how far the original is from the new content); None without one."""
    from pacerplus.core.artefacts import read_npz
    from pacerplus.core.catalogue import SIM as RUN_SIM

    if scene.segment_dir is None or pl.ped.source is None:
        return None
    path = RUN_SIM.path(scene.segment_dir, pl.ped.source, variant=scene.variant)
    if not path.is_file():
        return None
    arrays, meta = read_npz(path)
    n = min(len(arrays["qpos"]), pl.reference.num_frames)
    ref = pl.reference.slice(0, n)
    return {"sim": str(path), "variant": scene.variant, "falls": int(meta.get("n_falls", len(meta.get("falls", [])))),
            "trajectory_error_m": trajectory_error(ref, arrays["qpos"][:n], k0),
            "content": [content_error(c, ref, arrays["joint_pos"][:n], k0) for c in pl.ped.content],
            "qpos": arrays["qpos"][:n]}


def log_camera(spec: AnimateSpec, scene: Scene) -> "LogCamera | None":
    """The log's camera the spec asks for (checked, nothing rendered), or None for the free camera."""
    from pacerplus.core.errors import InputError

    if spec.camera.log is None:
        return None
    where = f"{spec.file}: camera.log"
    if scene.camera is None:
        raise InputError(f"{where}: the {scene.name} scene has no log camera (use a run or preset scene)")
    return scene.camera(spec.camera.log, where)


def camera_summary(spec: AnimateSpec, cam: "LogCamera | None") -> dict[str, Any]:
    """animate.json `camera`: which camera the scene video used and whether it drew over the log's images."""
    if cam is None:
        return {"kind": "free"}
    return {"kind": "log", "name": cam.name, "log_image_size": [cam.width, cam.height],
            "over_log_images": bool(spec.camera.image and cam.images is not None)}


def report_md(peds: list[dict[str, Any]]) -> str:
    """The run's edited pedestrians, original and edited side by side (Markdown)."""
    def mm(cs: list[dict[str, Any]]) -> str:
        return ", ".join("n/a" if c["tracking_error_mm"] is None else f"{c['tracking_error_mm']:.0f}" for c in cs) or "-"

    rows = ["| pedestrian | edited as | falls (original / edited) | trajectory error m (original / edited) | "
            "content joints' error mm (original / edited) | video |", "|---|---|---|---|---|---|"]
    for m in peds:
        o = m.get("original")
        if o is None:
            continue
        rows.append(f"| {m['from']} | {m['id']} | {o['falls']} / {m['falls']} | {o['trajectory_error_m']:.3f} / "
                    f"{m['trajectory_error_m']:.3f} | {mm(o['content'])} / {mm(m['content'])} | "
                    f"[{m['folder']}/{COMPARE_VIDEO}]({m['folder']}/{COMPARE_VIDEO}) |")
    return "# Original and edited pedestrians\n\n" + "\n".join(rows) + "\n"


def animate(spec_in: Path | AnimateSpec, out: Path | None, opts: AnimateOptions = AnimateOptions()) -> AnimateResult:
    from pacerplus.core.settings import RunSettings, from_section
    from pacerplus.motion.export import ExportInfo, export_motion
    from pacerplus.core.artefacts import json_safe
    from pacerplus.pipeline.track import check_out_dir, simulate_and_score
    from pacerplus.stages.simulate.budget import check as simulate_preflight
    from pacerplus.stages.simulate.settings import SimulateSettings

    spec = spec_in if isinstance(spec_in, AnimateSpec) else load_spec(spec_in)
    if out is not None:
        check_out_dir(out, opts.force, "animate")
    config = load_config(opts.config, {"simulate": {"controller": opts.controller}} if opts.controller else None)
    s = from_section(SimulateSettings, config["simulate"], "simulate")
    simulate_preflight(config)
    scene = load_scene(spec)
    planned = plan(spec, scene)
    log_cam = log_camera(spec, scene)
    out = output_dir(spec, scene, out, opts.force)
    run = from_section(RunSettings, config["run"], "run")

    out.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    peds: list[dict[str, Any]] = []
    qpos: list[np.ndarray] = []
    starts: list[float] = []  # s: each pedestrian's first frame on the scene's time base
    for pl in planned:
        folder = out / path_component(pl.ped.id, "pedestrian id")
        folder.mkdir(exist_ok=True)
        files.append(pl.reference.save(folder / REFERENCE))
        sim = simulate_and_score(pl.reference, pl.mask, pl.variant, config, scene.terrain, pl.ped.id, folder / SIM)
        files.append(sim.sim_path)
        from pacerplus.core.catalogue import read_sim_motion

        clip = read_sim_motion(sim.sim_path)
        info = ExportInfo(segment=scene.name, pedestrian=pl.ped.id, variant=EXPORT_VARIANT, source=sim.sim_path)
        for fmt in EXPORT_FORMATS:
            files += export_motion(clip, fmt, folder, info)
        qpos.append(sim.arrays["qpos"])
        starts.append(pl.reference.t0 + (scene.t0 if pl.ped.source is None else 0.0))
        peds.append({
            "id": pl.ped.id, "from": pl.ped.source, "folder": folder.name, "frames": pl.reference.num_frames,
            "duration_s": pl.reference.duration, "variant": pl.variant, "start_frame": sim.start_frame,
            "falls": len(sim.res.falls), "fall_events": sim.res.falls,
            "trajectory_error_m": trajectory_error(pl.reference, sim.arrays["qpos"], sim.start_frame),
            "content": [content_error(c, pl.reference, sim.arrays["joint_pos"], sim.start_frame) for c in pl.ped.content],
            "cpu_s": sim.res.cpu_seconds, "wall_s": sim.wall_s, "cpu_s_per_sim_s": sim.cost, **sim.by_set,
        })
        orig = original(scene, pl, sim.start_frame)
        if orig is not None:
            orig_qpos = orig.pop("qpos")
            peds[-1]["original"] = orig
            if opts.video:
                from pacerplus.animate.video import side_by_side
                from pacerplus.motion.render import encode_mp4
                from pacerplus.stages.report.settings import ReportSettings

                r = from_section(ReportSettings, config["report"], "report")
                frames = side_by_side(orig_qpos, sim.arrays["qpos"], ("original", "edited"), scene.terrain, r.panel_width,
                                      r.panel_height, r.camera_distance, int(round(r.max_video_seconds * 30)))
                files.append(encode_mp4(folder / COMPARE_VIDEO, frames, 30.0))
    if opts.video:
        from pacerplus.animate.video import scene_frames
        from pacerplus.motion.render import encode_mp4
        from pacerplus.stages.report.settings import ReportSettings

        r = from_section(ReportSettings, config["report"], "report")
        n = int(round(r.max_video_seconds * 30))
        if log_cam is None:
            frames = scene_frames(qpos, scene.terrain, scene.props, spec.camera, n)
        else:
            from pacerplus.animate.video import log_camera_frames

            frames = log_camera_frames(qpos, starts, scene.terrain, scene.props, log_cam, spec.camera.width,
                                       spec.camera.image, n)
        files.append(encode_mp4(out / VIDEO, frames, 30.0))
    summary = json_safe({
        **provenance(config, run.seed), "spec": str(spec.file), "scene": {"kind": spec.scene_kind, "name": scene.name},
        "controller": s.controller, "camera": camera_summary(spec, log_cam), "pedestrians": peds,
    })
    files.append(write_json(out / SUMMARY, summary, schema=SUMMARY_SCHEMA))
    import yaml

    from pacerplus.core.artefacts import write_bytes

    files.append(write_bytes(out / SPEC_COPY, yaml.safe_dump(spec.data, sort_keys=False).encode()))
    if any("original" in m for m in summary["pedestrians"]):
        files.append(write_bytes(out / REPORT, report_md(summary["pedestrians"]).encode()))
    return AnimateResult(out, files, summary, [ped_line(m) for m in summary["pedestrians"]])
