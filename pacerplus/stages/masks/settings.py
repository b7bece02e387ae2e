"""Typed settings of the masks stage: the `masks` section of the config (defaults = configs/default.yaml)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class MaskEdit:
    part: str  # a body-part preset (lower, upper, left_arm, right_arm, whole) or a joint name
    action: str  # "force" (track) or "drop" (infill)
    start: float | None = None  # seconds from the first frame; None = from the start
    end: float | None = None  # seconds from the first frame; None = to the end


@dataclass(frozen=True)
class MasksSettings:
    threshold_on: float = 0.5  # a joint becomes trusted when its confidence reaches this
    threshold_off: float = 0.35  # ... and stays trusted until it drops below this (hysteresis)
    whole_body_fraction: float = 1.0  # frames with at least this share of trusted joints track the whole body
    min_run_frames: int = 5  # trusted runs shorter than this (30 Hz frames) are dropped
    fill_gap_frames: int = 0  # untrusted gaps shorter than this between trusted runs are filled
    edits: tuple[MaskEdit, ...] = ()  # on-demand edits, applied in order
    edits_file: str | None = None  # optional YAML file with more edits (same form), applied after `edits`
