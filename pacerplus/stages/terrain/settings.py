"""Typed settings of the terrain stage, read from the `terrain` section of the config."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any


@dataclass(frozen=True)
class TerrainSettings:
    """Every knob of the terrain stage (documented in configs/default.yaml, section `terrain`)."""

    cell_size: float = 0.05
    corridor_radius: float = 3.0
    grid_margin: float = 0.5
    box_margin: float = 0.3
    max_range: float = 75.0
    max_height_from_feet: float = 1.0
    voxel_size: float = 0.03
    outlier_neighbors: int = 16
    outlier_std_ratio: float = 3.0
    normal_radius: float = 0.2
    normal_max_neighbors: int = 30
    max_normal_tilt_deg: float = 35.0
    envelope_cell: float = 0.25
    envelope_window: float = 3.0
    max_height_above_envelope: float = 0.35
    min_points_per_cell: int = 1
    denoise: bool = True
    fill_radius: float = 0.25
    smooth_sigma_height: float = 0.03
    smooth_sigma_space: float = 0.1
    foot_prior: bool = True
    foot_prior_clearance: float = 0.3
    foot_prior_median: int = 5
    pedestrian_check_radius: float = 1.5
    min_ground_points_per_pedestrian: int = 5
    on_missing_lidar: str = "flat"
    fallback_size: float = 10.0
    mesh_stride: int = 1
    mesh_max_vertices: int = 1_000_000
    png_max_side: int = 2048
    max_grid_cells: int = 40_000_000

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> "TerrainSettings":
        """Settings from a merged config (its `terrain` section); unknown keys are ignored."""
        section = dict(config.get("terrain", {}))
        names = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in section.items() if k in names})
