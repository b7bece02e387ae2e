"""Where the project's own files live (schemas, configs, shipped models and data)."""

from __future__ import annotations

from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent
REPO_DIR = PACKAGE_DIR.parent
SCHEMA_DIR = REPO_DIR / "data_schemas"
CONFIG_DIR = REPO_DIR / "configs"
MODELS_DIR = REPO_DIR / "models"
DATA_DIR = REPO_DIR / "data"
DEFAULT_CONFIG = CONFIG_DIR / "default.yaml"
SKELETON_YAML = PACKAGE_DIR / "body" / "smpl24_skeleton.yaml"
SNAKEFILE = REPO_DIR / "Snakefile"
