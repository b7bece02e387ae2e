"""`pacerplus config list|show|path [NAME]`: the configs shipped inside the package.

A wheel install has no repository: this is how a user reads the default config (every knob, its
default and a comment), the training configs and the executor profiles, and starts their own:
`pacerplus config show > my.yaml`, edit, `pacerplus run LOG --out RUN --config my.yaml` (a user
file is merged over the default, so it may keep only the keys it changes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pacerplus.core.errors import UsageError
from pacerplus.core.paths import CONFIG_DIR, shipped_configs

NAME = "config"
HELP = "list, print or locate the shipped configs (default, train/*, profiles/*), to start your own from"


def add_arguments(p: argparse.ArgumentParser) -> None:
    sub = p.add_subparsers(dest="config_command", metavar="ACTION", required=True)
    sub.add_parser("list", help="the shipped configs' names and paths")
    for action, text in (("show", "print a shipped config (start your own: `pacerplus config show > my.yaml`)"),
                         ("path", "print where a shipped config (or a profile's folder, e.g. profiles/slurm) lies")):
        a = sub.add_parser(action, help=text)
        a.add_argument("name", nargs="?", default="default",
                       help="config name, as `pacerplus config list` gives it (default: default)")


def locate(name: str) -> Path:
    """The shipped config file `name` ('default', 'train/smoke'; '.yaml' optional) or a folder
    under configs/ ('profiles/slurm'); a UsageError naming the known ones otherwise."""
    configs = shipped_configs()
    key = name.removesuffix(".yaml").strip("/")
    if key in configs:
        return configs[key]
    folder = CONFIG_DIR / key
    if key and ".." not in Path(key).parts and folder.is_dir():
        return folder
    raise UsageError(f"{name}: no such shipped config (known: {', '.join(configs)})")


def run(args: argparse.Namespace) -> int:
    if args.config_command == "list":
        configs = shipped_configs()
        width = max(map(len, configs))
        for key, path in configs.items():
            print(f"{key:<{width}}  {path}")
        return 0
    path = locate(args.name)
    if args.config_command == "path":
        print(path)
        return 0
    if path.is_dir():
        raise UsageError(f"{args.name}: a folder ({path}); `pacerplus config show` prints one file, e.g. {args.name}/config")
    sys.stdout.write(path.read_text())
    return 0
