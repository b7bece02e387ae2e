"""`pacerplus import-video VIDEO --out LOG`: a plain video (mp4 / avi / mov / frame folder) as a Waymo v2
log with estimated pedestrian tracks, for `pacerplus run` (pacerplus.video; docs/video.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

NAME = "import-video"
HELP = "turn a plain video (mp4/avi/mov or a folder of frames) into a log: detected, tracked people on the ground"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from pacerplus.video.camera import DEFAULT_FOV, PERSON_HEIGHT

    p.add_argument("video", type=Path, help="video file (mp4, avi, mov, ...) or a folder of frames (jpg/png, in name order)")
    p.add_argument("--out", type=Path, required=True, help="output log folder (new or empty)")
    cam = p.add_mutually_exclusive_group()
    cam.add_argument("--fov", type=float, default=None,
                     help=f"horizontal field of view, degrees (20-150; default {DEFAULT_FOV:g})")
    cam.add_argument("--intrinsics", default=None, help="fx,fy,cx,cy in pixels (instead of --fov)")
    p.add_argument("--camera-height", type=float, default=None, help="camera height above the ground, m "
                   "(default: estimated from the people)")
    p.add_argument("--pitch", type=float, default=None, help="camera pitch, degrees, + = looking down "
                   "(default: estimated from the people)")
    p.add_argument("--person-height", type=float, default=PERSON_HEIGHT,
                   help=f"the people's assumed mean height, m (default {PERSON_HEIGHT:g})")
    p.add_argument("--fps", type=float, default=None, help="the video's frame rate (needed for a folder of frames; "
                   "overrides the container's)")
    p.add_argument("--start", type=float, default=None, help="first second of the video to import")
    p.add_argument("--end", type=float, default=None, help="second of the video to stop at")
    p.add_argument("--segment", default=None, help="segment name (default: video_<file name>)")


def run(args: argparse.Namespace) -> int:
    from pacerplus.core.errors import UsageError
    from pacerplus.video.importer import ImportOptions, import_video

    if not 1.0 <= args.person_height <= 2.3:
        raise UsageError(f"--person-height {args.person_height:g}: expected 1.0-2.3 m")
    opts = ImportOptions(fov=args.fov, intrinsics=args.intrinsics, camera_height=args.camera_height, pitch=args.pitch,
                         fps=args.fps, start=args.start, end=args.end, person_height=args.person_height,
                         segment=args.segment)
    with _Progress() as progress:
        result = import_video(args.video, args.out, opts, progress=progress, say=progress.say)
    people = "person" if result.tracks == 1 else "people"
    print(f"{result.segment}: {result.frames} frames at 30 Hz, {result.tracks} {people} tracked "
          f"({result.seconds:.0f} s, {result.detector_calls} detector runs)")
    print("no LiDAR in this log: terrain falls back to flat ground; 3D boxes are estimated from the video")
    print(f"wrote {args.out} (metadata: {result.metadata})")
    return 0


class _Progress:
    """A rich progress bar on a terminal; a line every 100 frames otherwise."""

    def __enter__(self) -> "_Progress":
        self.bar = None
        self.task = None
        if sys.stderr.isatty():
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("importing"), BarColumn(), MofNCompleteColumn(), TimeRemainingColumn())
            self.bar.__enter__()
        return self

    def __call__(self, done: int, total: int) -> None:
        if self.bar is not None:
            if self.task is None:
                self.task = self.bar.add_task("import", total=total)
            self.bar.update(self.task, completed=min(done, total))
        elif done % 100 == 0:
            print(f"importing: frame {done}/{total}", file=sys.stderr, flush=True)

    def say(self, line: str) -> None:
        (self.bar.console.print if self.bar is not None else print)(line)

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)
