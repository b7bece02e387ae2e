"""The `pacerplus` command line: one sub-command per module in `pacerplus.pipeline.commands`.

Each command module exposes ``NAME``, ``HELP`` and ``add_arguments(parser)`` and ``run(args) -> int``.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import sys
from types import ModuleType

from pacerplus import __version__
from pacerplus.core.errors import EXIT_ENVIRONMENT, EXIT_SIGINT, PacerError
from pacerplus.pipeline.run_process import WRITE_ERRNOS, Interrupted, folder_problem

# Sub-command modules, in the order `--help` lists them.
COMMAND_MODULES: tuple[str, ...] = (
    "inspect",
    "run",
    "stage",
    "synth",
    "import_video",
    "convert",
    "motion",
    "track",
    "animate",
    "keypoints",
    "report",
    "export",
    "results",
    "train",
    "config",
)


def _load_commands() -> list[ModuleType]:
    mods = []
    for name in COMMAND_MODULES:
        try:
            mods.append(importlib.import_module(f"pacerplus.pipeline.commands.{name}"))
        except ModuleNotFoundError as exc:  # a command whose module has not landed yet
            if exc.name != f"pacerplus.pipeline.commands.{name}":
                raise
    return mods


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="pacerplus",
        description="Reconstruct pedestrians from driving logs as physically simulated humanoids.",
    )
    parser.add_argument("--version", action="version", version=f"pacerplus {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for mod in _load_commands():
        p = sub.add_parser(mod.NAME, help=mod.HELP, description=mod.HELP)
        mod.add_arguments(p)
        p.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(levelname)s %(name)s: %(message)s",
    )
    logging.getLogger("OpenGL").setLevel(logging.WARNING)  # PyOpenGL's import-time notes are not ours
    try:
        return int(args._run(args) or 0)
    except PacerError as exc:
        print(f"pacerplus {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Interrupted as exc:
        print(f"pacerplus {args.command}: interrupted ({exc}): every job was stopped; rerun to resume", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"pacerplus {args.command}: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except OSError as exc:
        if exc.errno not in WRITE_ERRNOS:
            raise
        print(f"pacerplus {args.command}: error: {folder_problem(exc)}", file=sys.stderr)
        return EXIT_ENVIRONMENT


if __name__ == "__main__":
    sys.exit(main())
