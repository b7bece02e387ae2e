"""`pacerplus animate SPEC --out DIR`: pedestrians with content (gestures, motion files) spliced onto
chosen body parts, simulated on the scene's terrain (pacerplus.animate; docs/animate.md)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.resources import headless_gl

NAME = "animate"
HELP = "put gestures or motion files on chosen body parts of run / new pedestrians and simulate them: sim.npz, exports, MP4"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from pacerplus.stages.simulate.controllers import CONTROLLERS

    p.add_argument("spec", type=Path, nargs="?", default=None,
                   help="scenario spec (YAML, data_schemas/animate.schema.json), e.g. examples/wave_at_car.yaml")
    p.add_argument("--text", default=None, help='the scenario in words instead of SPEC, e.g. "ped_3 waves with the right hand '
                   'from 2 s to 4 s; a new pedestrian walks from (0, 0) to (10, 2) at 1.2 m/s talking on the phone" (docs/animate.md)')
    p.add_argument("--scene", default="flat", help="with --text: flat (default), preset:NAME[:SCENARIO] or run:DIR[:SEGMENT]")
    p.add_argument("--out", type=Path, default=None,
                   help="output folder (must be empty unless --force); default for a run's scene: RUN/<segment>/animate/<spec name>, "
                        "beside the run's own files, never overwritten")
    p.add_argument("--controller", default=None, choices=sorted(CONTROLLERS),
                   help="simulate.controller (default: the config's, speed)")
    p.add_argument("--config", type=Path, default=None, help="user config merged over the defaults (simulate, run, report sections)")
    p.add_argument("--camera", default=None, metavar="free|log:NAME",
                   help="the scene MP4's camera instead of the spec's: free, or log:NAME (e.g. log:FRONT) for the log's "
                        "camera of a run or preset scene, over the log's image where the scene has it")
    p.add_argument("--no-video", action="store_true", help="skip the scene MP4")
    p.add_argument("--force", action="store_true", help="write into a non-empty output folder")


def run(args: argparse.Namespace) -> int:
    headless_gl()
    from pacerplus.animate.runner import AnimateOptions, animate
    from pacerplus.core.errors import UsageError

    if (args.spec is None) == (args.text is None):
        raise UsageError("give SPEC or --text, one of them")
    spec = args.spec
    if args.text is not None:
        from pacerplus.animate.spec import parse_spec
        from pacerplus.animate.text import scene_option, text_to_spec

        spec = parse_spec(text_to_spec(args.text, scene_option(args.scene)), Path.cwd() / "--text")
    if args.camera is not None:
        from pacerplus.animate.spec import load_spec, with_camera

        spec = with_camera(spec if not isinstance(spec, Path) else load_spec(spec), args.camera)
    opts = AnimateOptions(controller=args.controller, config=args.config, force=args.force, video=not args.no_video)
    result = animate(spec, args.out, opts)
    for line in result.lines:
        print(line)
    print(f"wrote {len(result.files)} file(s) in {result.out_dir}")
    return 0
