"""Where the package's shipped files live: configs, schemas, models, motion data, the workflow.

All of them are package data inside `pacerplus/` (so a wheel carries them), found through
importlib.resources. pip installs a wheel as plain files, so `files("pacerplus")` is a real
directory; Snakemake and onnxruntime need real paths, which `shipped_path` gives (as_file).
"""

from __future__ import annotations

import atexit
from contextlib import ExitStack
from importlib.resources import as_file, files
from pathlib import Path

_RESOURCES = files("pacerplus")
_EXTRACTED = ExitStack()  # files as_file had to copy out (only for a zipped package); removed at exit
atexit.register(_EXTRACTED.close)


def shipped_path(relative: str = "") -> Path:
    """A real filesystem path of the shipped file or folder `relative` (e.g. 'configs/default.yaml';
    '' = the package folder)."""
    resource = _RESOURCES.joinpath(*relative.split("/")) if relative else _RESOURCES
    return _EXTRACTED.enter_context(as_file(resource))


PACKAGE_DIR = shipped_path()
SCHEMA_DIR = shipped_path("data_schemas")
CONFIG_DIR = shipped_path("configs")
TRAIN_CONFIG_DIR = CONFIG_DIR / "train"
PROFILES_DIR = CONFIG_DIR / "profiles"
MODELS_DIR = shipped_path("models")
DATA_DIR = shipped_path("data")
MOTIONS_DIR = DATA_DIR / "motions"
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"
SKELETON_YAML = shipped_path("body/smpl24_skeleton.yaml")
WORKFLOW_DIR = shipped_path("workflow")
SNAKEFILE = WORKFLOW_DIR / "Snakefile"


def resolve_shipped(path: str | Path) -> Path:
    """A config's file path: absolute as given; relative from the package's shipped files
    (so 'models/blazepose_full.onnx' is the shipped model wherever the package is installed)."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else PACKAGE_DIR / p


def shipped_configs() -> dict[str, Path]:
    """The shipped config files by name: their path under configs/ without '.yaml'
    ('default', 'train/smoke', 'profiles/slurm/config'), sorted."""
    return {p.relative_to(CONFIG_DIR).with_suffix("").as_posix(): p for p in sorted(CONFIG_DIR.rglob("*.yaml"))}
