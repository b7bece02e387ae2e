"""`pacerplus motion convert|generate|show`: bring motions in and out, make procedural pedestrians, look at them."""

from __future__ import annotations

import argparse
import logging
import os
from pathlib import Path

from pacerplus.core.artefacts import provenance
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip

NAME = "motion"
HELP = "motion tools: convert AMASS/BVH/DeepMimic/clip files, generate procedural pedestrians, render clips"
log = logging.getLogger("pacerplus.motion")


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="motion_command", metavar="ACTION", required=True)
    c = sub.add_parser("convert", help="any supported motion file -> clip .npz, BVH or AMASS-style .npz")
    c.add_argument("input", type=Path, help="input: .npz (MotionClip, AMASS/SMPL or simulate's sim.npz), .bvh, DeepMimic .txt/.json")
    c.add_argument("-o", "--out", type=Path, required=True, help="output: .npz (MotionClip) or .bvh")
    c.add_argument("--amass", action="store_true", help="write the .npz output in AMASS style instead of a MotionClip")
    c.add_argument("--up", choices=("z", "y"), default="z", help="world up axis of an AMASS/SMPL input (or output with --amass)")
    add_bvh_arguments(c)
    c.add_argument("--fps", type=float, default=30.0, help="output frame rate (default 30)")
    c.add_argument("--cycles", type=int, default=1, help="DeepMimic: repeat a looping clip this many times")
    g = sub.add_parser("generate", help="procedural pedestrian from a YAML spec (path, speed, gestures, stops, seed)")
    g.add_argument("spec", type=Path, help="YAML spec, e.g. {path: [[0,0],[8,0]], speed: 1.3, gestures: [{name: wave_right, t0: 1, t1: 4}]}")
    g.add_argument("-o", "--out", type=Path, required=True, help="output: .npz (MotionClip) or .bvh")
    g.add_argument("--terrain", type=Path, default=None, help="HeightGrid .npz to walk on (default: flat ground at z = 0)")
    g.add_argument("--seed", type=int, default=None, help="override the spec's seed")
    s = sub.add_parser("show", help="render a clip to MP4 (MuJoCo offscreen) or a PNG contact sheet")
    s.add_argument("clip", type=Path, help="MotionClip .npz (or any file `convert` reads)")
    s.add_argument("-o", "--out", type=Path, required=True, help="output: .mp4 (video) or .png (contact sheet)")
    s.add_argument("--terrain", type=Path, default=None, help="HeightGrid .npz to draw under the clip")
    s.add_argument("--width", type=int, default=640)
    s.add_argument("--height", type=int, default=480)
    s.add_argument("--frames", type=int, default=8, help="contact sheet: number of frames")
    s.add_argument("--azimuth", type=float, default=120.0, help="camera azimuth (deg)")
    s.add_argument("--elevation", type=float, default=-15.0, help="camera elevation (deg)")
    s.add_argument("--distance", type=float, default=4.0, help="camera distance (m)")


def add_bvh_arguments(p: argparse.ArgumentParser) -> None:
    """--name-map, --bvh-scale, --bvh-up (`motion convert`, `track`). Their values are checked by
    load_bvh, so a bad one is one line naming the file, like a malformed file."""
    from pacerplus.motion.bvh import NAME_MAPS, UNITS, UP_AXES

    p.add_argument("--name-map", default=None, metavar="MAP",
                   help=f"BVH joint names: {' | '.join(NAME_MAPS)} or a YAML/JSON file {{BVH name: our joint or null}} "
                        "(default: detected, the built-in map naming the most joints)")
    p.add_argument("--bvh-scale", default=None, metavar="UNIT",
                   help=f"BVH length unit: {' | '.join(UNITS)} or metres per unit, e.g. 0.01 "
                        "(default: detected from the leg length)")
    p.add_argument("--bvh-up", default="auto", metavar="AXIS",
                   help=f"BVH up axis: auto | {' | '.join(UP_AXES)} (default auto: from the rest pose, else the motion); "
                        "a negative axis as --bvh-up=-y")


def read_any(path: Path, up: str = "z", name_map: str | None = None, fps: float | None = 30.0, cycles: int = 1,
             bvh_scale: str | float | None = None, bvh_up: str | None = None) -> MotionClip:
    """A MotionClip from any supported file, by extension and content. `name_map`, `bvh_scale`,
    `bvh_up`: load_bvh's name_map / scale / up, checked there (a bad value is one line naming the file)."""
    if not path.exists():
        raise InputError(f"{path}: file not found")
    suffix = path.suffix.lower()
    if suffix != ".bvh" and (name_map is not None or bvh_scale is not None or bvh_up not in (None, "auto")):
        log.warning("%s: --name-map, --bvh-scale and --bvh-up apply to BVH files only; ignored", path)
    if suffix == ".bvh":
        from pacerplus.motion.bvh import load_bvh

        return load_bvh(path, name_map=name_map, fps=fps, scale=bvh_scale, up=bvh_up)
    if suffix in (".txt", ".json"):
        from pacerplus.motion.deepmimic import load_deepmimic

        return load_deepmimic(path, fps=fps or 30.0, cycles=cycles)
    if suffix == ".npz":
        import numpy as np

        with np.load(path, allow_pickle=False) as z:
            is_clip = "local_quat" in z.files and "root_pos" in z.files
            is_sim = "qpos" in z.files and "t" in z.files and "fall" in z.files
        if is_sim:  # simulate's (or track's) sim.npz: already 30 Hz, its timestamps in the clip's meta
            from pacerplus.core.catalogue import read_sim_motion

            clip = read_sim_motion(path)
            if fps and abs(clip.fps - fps) > 1e-9:  # the per-frame lists no longer match the frames
                clip = clip.resample(fps)
                clip.meta = {k: v for k, v in clip.meta.items() if k not in ("timestamps", "fall_frames")}
            return clip
        if is_clip:
            clip = MotionClip.load(path)
            return clip.resample(fps) if fps and abs(clip.fps - fps) > 1e-9 else clip
        from pacerplus.motion.amass import load_amass

        return load_amass(path, up=up, fps=fps)
    raise InputError(f"{path}: unsupported motion file (expected .npz, .bvh, .txt or .json)")


def write_any(clip: MotionClip, out: Path, amass: bool = False, up: str = "z", seed: int | None = None) -> Path:
    suffix = out.suffix.lower()
    if suffix == ".bvh":
        from pacerplus.motion.bvh import write_bvh

        return write_bvh(clip, out)
    if suffix == ".npz":
        if amass:
            from pacerplus.motion.amass import write_amass

            return write_amass(clip, out, up=up)
        return clip.save(out, provenance=provenance(None, seed))
    raise InputError(f"{out}: unsupported output (expected .npz or .bvh)")


def _terrain(path: Path | None) -> HeightGrid | None:
    return HeightGrid.load(path) if path is not None else None


def run(args: argparse.Namespace) -> int:
    if args.motion_command == "convert":
        clip = read_any(args.input, up=args.up, name_map=args.name_map, fps=args.fps, cycles=args.cycles,
                        bvh_scale=args.bvh_scale, bvh_up=args.bvh_up)
        out = write_any(clip, args.out, amass=args.amass, up=args.up)
        log.info("%s: %d frames at %g Hz -> %s", args.input, clip.num_frames, clip.fps, out)
        return 0
    if args.motion_command == "generate":
        from pacerplus.motion.procedural import PedestrianSpec, generate

        spec = PedestrianSpec.from_yaml(args.spec)
        if args.seed is not None:
            spec.seed = args.seed
        clip = generate(spec, terrain=_terrain(args.terrain))
        out = write_any(clip, args.out, seed=spec.seed)
        log.info("generated %d frames (%.1f s) -> %s", clip.num_frames, clip.duration, out)
        return 0
    if args.motion_command == "show":
        os.environ.setdefault("MUJOCO_GL", "osmesa")  # headless by default; read when mujoco is first imported
        from pacerplus.motion.render import contact_sheet, render_video

        clip = read_any(args.clip)
        camera = dict(azimuth=args.azimuth, elevation=args.elevation, distance=args.distance)
        suffix = args.out.suffix.lower()
        if suffix == ".mp4":
            render_video(clip, args.out, terrain=_terrain(args.terrain), width=args.width, height=args.height, **camera)
        elif suffix == ".png":
            contact_sheet(clip, args.out, terrain=_terrain(args.terrain), n=args.frames, width=args.width // 2,
                          height=args.height // 2, **camera)
        else:
            raise InputError(f"{args.out}: expected an .mp4 or .png output")
        log.info("rendered %s", args.out)
        return 0
    raise InputError(f"unknown motion action {args.motion_command!r}")
