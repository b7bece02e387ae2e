"""`pacerplus export RUN --format bvh|amass|glb --out DIR`: a run's simulated pedestrians as motion files.

One file per pedestrian (pacerplus.motion.export), world frame, 30 Hz, with the log's timestamps.
Everything is checked before anything is written; an existing output is kept unless --force.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.catalogue import SIM, find_segment_dir, read_segment, read_sim_motion
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component
from pacerplus.motion.export import FORMATS, ExportInfo, export_motion, output_paths

NAME = "export"
HELP = "export a run's simulated pedestrians as BVH, AMASS-style .npz or animated glTF (.glb)"
VARIANTS = ("masked", "full")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, help="run folder (the --out of `pacerplus run`)")
    p.add_argument("--segment", default=None, help="segment name (needed when the run holds several)")
    p.add_argument("--pedestrian", action="extend", nargs="+", default=None, metavar="ID",
                   help="pedestrian id(s) to export (default: every pedestrian of the segment)")
    p.add_argument("--variant", choices=VARIANTS, default="masked", help="which simulation (default masked)")
    p.add_argument("--format", choices=tuple(FORMATS), required=True, help="bvh (+ JSON sidecar), amass (.npz) or glb")
    p.add_argument("--out", type=Path, required=True, help="output folder (made if missing)")
    p.add_argument("--force", action="store_true", help="overwrite existing output files")


def run(args: argparse.Namespace) -> int:
    seg_dir = find_segment_dir(args.run_dir, args.segment)
    seg = read_segment(seg_dir)
    known = list(seg["pedestrians"])
    wanted = list(dict.fromkeys(args.pedestrian)) if args.pedestrian else known
    if not wanted:
        raise InputError(f"{seg_dir}: segment {seg['segment']!r} has no pedestrians to export")
    unknown = [p for p in wanted if p not in known]
    if unknown:
        raise InputError(f"{seg_dir}: unknown pedestrian(s) {', '.join(map(repr, unknown))} "
                         f"(segment {seg['segment']!r} has {', '.join(map(repr, known)) or 'none'})")
    sims = {p: SIM.path(seg_dir, p, variant=args.variant) for p in wanted}
    missing = [p for p, path in sims.items() if not path.is_file()]
    if missing:
        raise InputError(f"{seg_dir}: no {args.variant!r} simulation for pedestrian(s) {', '.join(map(repr, missing))} "
                         f"(missing {sims[missing[0]]}; run the simulate stage with variant {args.variant})")
    taken = [q for p in wanted for q in output_paths(args.out, p, args.variant, args.format) if q.exists()]
    if taken and not args.force:
        raise InputError(f"{taken[0]}: exists ({len(taken)} output file(s) in the way); pass --force to overwrite")
    shift = tuple(float(v) for v in seg.get("origin_shift", (0.0, 0.0, 0.0)))
    written = []
    for ped in wanted:
        clip = read_sim_motion(sims[ped])
        info = ExportInfo(segment=seg["segment"], pedestrian=ped, variant=args.variant, source=sims[ped], origin_shift=shift)
        paths = export_motion(clip, args.format, args.out, info)
        falls = len(clip.meta.get("fall_frames", []))
        print(f"{ped!r}: {clip.num_frames} frames ({clip.duration:.2f} s from t0 {clip.t0:.6f} s, {falls} fall frame(s)) -> "
              + ", ".join(str(q) for q in paths))
        written += paths
    print(f"exported {len(wanted)} pedestrian(s) of segment {seg['segment']!r} ({args.variant}, {args.format}): "
          f"{len(written)} file(s) in {args.out}")
    return 0
