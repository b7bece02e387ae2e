"""`pacerplus track MOTION --out DIR`: simulate one motion file on the humanoid (no log) and score it
against the input (pacerplus.pipeline.track; docs/track.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.resources import headless_gl

NAME = "track"
HELP = "simulate a motion file (BVH, AMASS .npz, DeepMimic, clip .npz) on the humanoid: sim.npz, metrics, MP4, BVH"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from pacerplus.pipeline.commands.motion import add_bvh_arguments

    p.add_argument("motion", type=Path, help="motion file: .bvh, AMASS/SMPL .npz, DeepMimic .txt/.json, clip .npz")
    p.add_argument("--out", type=Path, required=True, help="output folder (must be empty unless --force)")
    p.add_argument("--terrain", default="flat", help="flat (default: ground at z = 0) or a HeightGrid .npz")
    p.add_argument("--mask", default=None, help="which joints are trusted when: PART@A-B[,...] in seconds, e.g. "
                   "legs@2-5,right_arm@0-10 (parts: lower, upper, legs, left_arm, right_arm, head, whole or a joint; "
                   "PART@none: never); hidden joints are infilled by the simulate stage's prior")
    from pacerplus.stages.simulate.controllers import CONTROLLERS

    p.add_argument("--controller", default=None, choices=sorted(CONTROLLERS),
                   help="simulate.controller (default: the config's, speed)")
    p.add_argument("--config", type=Path, default=None, help="user config merged over the defaults (simulate, run, report sections)")
    add_bvh_arguments(p)
    p.add_argument("--no-video", action="store_true", help="skip the side-by-side MP4")
    p.add_argument("--force", action="store_true", help="write into a non-empty output folder")


def run(args: argparse.Namespace) -> int:
    headless_gl()
    from pacerplus.pipeline.track import TrackOptions, track

    terrain = None if args.terrain == "flat" else Path(args.terrain)
    opts = TrackOptions(terrain=terrain, mask=args.mask, controller=args.controller, config=args.config,
                        force=args.force, video=not args.no_video,
                        name_map=args.name_map, bvh_scale=args.bvh_scale, bvh_up=args.bvh_up)
    result = track(args.motion, args.out, opts)
    print(result.line)
    print("wrote " + ", ".join(str(p) for p in result.files.values()))
    return 0
