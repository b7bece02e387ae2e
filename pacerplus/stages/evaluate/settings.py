"""Typed settings of the evaluate stage: config section `evaluate` (defaults == configs/default.yaml)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class EvaluateSettings:
    """The `evaluate` section (metric definitions: docs/CONVENTIONS.md)."""

    baselines: tuple[str, ...] = ("kinematic", "interpolated", "physics_full", "physics_masked")  # table rows, in order
    reference: str = "auto"  # auto (ground_truth, else lidar_hkp, else tracked) or one of those
    fall_height: float = 0.5  # m: a pelvis lower than this above the terrain is a fall frame
