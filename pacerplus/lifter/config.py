"""The lifter's training config: configs/train/lifter.yaml (the one source of its defaults), a
user file merged over it, validated against data_schemas/train_lifter.schema.json, as typed
frozen dataclasses."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pacerplus.core.config import deep_merge, load_yaml_file, validate
from pacerplus.core.errors import ConfigError
from pacerplus.core.paths import TRAIN_CONFIG_DIR
from pacerplus.core.settings import from_section, to_section

LIFTER_DEFAULT = TRAIN_CONFIG_DIR / "lifter.yaml"
LIFTER_SCHEMA = "train_lifter.schema.json"
TRAIN_DEFAULT = TRAIN_CONFIG_DIR / "default.yaml"
TRAIN_SCHEMA = "train.schema.json"


@dataclass(frozen=True)
class Motions:
    clips: int
    seed: int
    held_out: int
    held_out_seed: int
    corpus: dict[str, Any]  # overrides of train/default.yaml's collect.corpus
    body_scale: tuple[float, float]
    bone_jitter: float
    marker_jitter: float


@dataclass(frozen=True)
class Camera:
    distance: tuple[float, float]
    height: tuple[float, float]
    pitch: tuple[float, float]
    roll: float
    hfov: tuple[float, float]
    width: tuple[int, int]
    aspect: tuple[float, float]
    principal_jitter: float
    speed: tuple[float, float]
    min_box_height: float
    across: float


@dataclass(frozen=True)
class Keypoints:
    noise: tuple[float, float]
    outliers: float
    box_scale: tuple[float, float]
    box_shift: float
    conf_spread: tuple[float, float]
    far_side: tuple[float, float]
    drop_joint: tuple[float, float]
    drop_frame: tuple[float, float]
    hidden_part: float
    hidden_guess: float
    box_clip: bool
    bad_frame: tuple[float, float]


@dataclass(frozen=True)
class Net:
    hidden: int
    blocks: int
    dropout: float


@dataclass(frozen=True)
class Train:
    steps: int
    batch_size: int
    lr: float
    lr_final: float
    weight_decay: float
    threads: int
    checkpoint_every: int
    eval_every: int
    eval_windows: int


@dataclass(frozen=True)
class Loss:
    position: float
    rotation: float
    fk: float


@dataclass(frozen=True)
class LifterConfig:
    seed: int
    window: int
    motions: Motions
    camera: Camera
    keypoints: Keypoints
    net: Net
    train: Train
    loss: Loss

    def to_dict(self) -> dict[str, Any]:
        return to_section(self)

    def corpus(self) -> dict[str, Any]:
        """The policy corpus section the motions are drawn from (train/default's, with the overrides)."""
        base = _mapping(TRAIN_DEFAULT)
        merged = deep_merge(base, {"collect": {"corpus": dict(self.motions.corpus)}})
        validate(merged, TRAIN_SCHEMA, f"{LIFTER_DEFAULT.name}: motions.corpus")
        return merged["collect"]["corpus"]


def _mapping(path: Path) -> dict[str, Any]:
    data = load_yaml_file(path, "training config") or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def load_lifter_config(path: str | Path | None = None) -> LifterConfig:
    """lifter.yaml with the user's file merged over it, validated, typed."""
    config = _mapping(LIFTER_DEFAULT)
    validate(config, LIFTER_SCHEMA, str(LIFTER_DEFAULT))
    source = str(LIFTER_DEFAULT)
    if path is not None:
        config = deep_merge(config, _mapping(Path(path)))
        source = str(path)
        validate(config, LIFTER_SCHEMA, source)
    cfg = from_section(LifterConfig, config, "")
    if cfg.window % 2 == 0:
        raise ConfigError(f"{source}: key 'window': must be odd (the centre frame is predicted), got {cfg.window}")
    for name in ("distance", "height", "pitch", "hfov", "width", "aspect", "speed"):
        lo, hi = getattr(cfg.camera, name)
        if lo > hi:
            raise ConfigError(f"{source}: camera.{name}: low {lo} > high {hi}")
    cfg.corpus()  # the merged motion corpus must validate too
    return cfg
