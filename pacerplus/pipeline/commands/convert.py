"""`pacerplus convert v1-to-v2 IN OUT [--force]`: Waymo v1 TFRecord segments -> the v2 Parquet layout."""

from __future__ import annotations

import argparse
from pathlib import Path

from pacerplus.core.errors import InputError

NAME = "convert"
HELP = "convert Waymo v1 TFRecord segments (a .tfrecord file or a folder of them) to the v2 Parquet layout"
DIRECTIONS = ("v1-to-v2",)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("direction", choices=DIRECTIONS, help="v1-to-v2: Waymo v1 .tfrecord -> v2 <OUT>/<component>/<segment>.parquet")
    p.add_argument("input", type=Path, help="a v1 .tfrecord file (one segment) or a folder of them")
    p.add_argument("out", type=Path, help="v2 log root to write (OUT/<component>/<segment>.parquet)")
    p.add_argument("--force", action="store_true",
                   help="write into a non-empty OUT (the same segments' files are replaced, other files kept)")


def run(args: argparse.Namespace) -> int:
    from pacerplus.io.waymo_v1.convert import convert
    from pacerplus.io.waymo_v1.detect import v1_inputs

    files = v1_inputs(args.input)
    if files is None:
        what = "not found" if not args.input.exists() else "is not a .tfrecord file and holds no *.tfrecord file"
        raise InputError(f"{args.input}: {what} (expected a Waymo v1 TFRecord file or a folder of them)")
    if args.input.is_dir() and args.out.resolve() == args.input.resolve():
        raise InputError(f"{args.out}: is the input folder; write the v2 log to another folder")
    if args.out.exists() and not args.out.is_dir():
        raise InputError(f"{args.out}: exists and is not a folder")
    if args.out.is_dir() and any(args.out.iterdir()) and not args.force:
        raise InputError(f"{args.out}: folder is not empty (pass --force to write the converted segments into it)")
    done = convert(files, args.out, on_segment=lambda c: print(c.line(), flush=True))
    print(f"wrote {len(done)} segment(s) under {args.out}")
    return 0
