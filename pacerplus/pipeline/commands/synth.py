"""`pacerplus synth --preset NAME --seed N --out DIR`: write synthetic Waymo v2 logs with ground truth."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pacerplus.core.resources import headless_gl

NAME = "synth"
HELP = "generate synthetic driving logs (Waymo v2 layout) with full-body pedestrian ground truth"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="tiny", help="tiny (2 s, tests), demo (8 s, 3 pedestrians), benchmark (14 scenarios)")
    p.add_argument("--seed", type=int, default=0, help="seed: clothing, colours, small path offsets")
    p.add_argument("--out", type=Path, required=True, help="output log root (DIR/<component>/<segment>.parquet)")
    p.add_argument("--width", type=int, default=None, help="image width (px), overrides the preset")
    p.add_argument("--height", type=int, default=None, help="image height (px), overrides the preset")
    p.add_argument("--only", default=None, help="comma-separated scenario names of the preset to generate")


def run(args: argparse.Namespace) -> int:
    headless_gl()
    from pacerplus.synth.generate import generate_preset

    only = args.only.split(",") if args.only else None
    with _Progress() as progress:
        results = generate_preset(args.preset, args.seed, args.out, width=args.width, height=args.height,
                                  only=only, progress=progress)
    for segment, timings in results:
        per = {k: f"{v:.1f}s" for k, v in sorted(timings.seconds.items())}
        print(f"{segment}: {timings.frames} frames  " + " ".join(f"{k}={v}" for k, v in per.items()))
    print(f"wrote {len(results)} segment(s) under {args.out}")
    return 0


class _Progress:
    """A rich progress bar on a terminal; one line per scenario otherwise."""

    def __enter__(self) -> "_Progress":
        self.tty = sys.stderr.isatty()
        self.bar = None
        if self.tty:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TimeRemainingColumn(), transient=False)
            self.bar.__enter__()
        self.tasks: dict[str, int] = {}
        return self

    def __call__(self, segment: str, done: int, total: int) -> None:
        if self.bar is not None:
            if segment not in self.tasks:
                self.tasks[segment] = self.bar.add_task(f"rendering {segment}", total=total)
            self.bar.update(self.tasks[segment], completed=done)
        elif done == total or done == 1 or done % 10 == 0:
            print(f"rendering {segment}: frame {done}/{total}", file=sys.stderr, flush=True)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
