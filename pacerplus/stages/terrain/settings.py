"""Typed settings of the terrain stage: the `terrain` section of the config."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TerrainSettings:
    """The `terrain` section (configs/default.yaml; docs/stages/terrain.md)."""

    cell_size: float = 0.05  # heightfield cell size (m)
    corridor_radius: float = 3.0  # keep returns within this xy distance (m) of a pedestrian's path
    grid_margin: float = 0.5  # border (m) of the grid beyond the corridor's bounding box
    box_margin: float = 0.3  # grow labelled object boxes by this (m) before dropping their returns
    max_range: float = 75.0  # ignore returns farther than this (m, xy) from the vehicle
    max_height_from_feet: float = 1.0  # drop returns farther (m) above/below the nearest foot height; 0 = off
    voxel_size: float = 0.03  # voxel downsampling size (m) before ground extraction
    outlier_neighbors: int = 16  # statistical outlier removal: neighbours per point
    outlier_std_ratio: float = 3.0  # ... std-dev multiple beyond which a return is dropped
    normal_radius: float = 0.2  # normal estimation search radius (m)
    normal_max_neighbors: int = 30  # ... and its neighbour cap
    max_normal_tilt_deg: float = 35.0  # ground normals lie within this angle of vertical
    envelope_cell: float = 0.25  # cell (m) of the lower-envelope grid
    envelope_window: float = 3.0  # morphological opening window (m), wider than a car
    max_height_above_envelope: float = 0.35  # ground lies at most this high (m) above the envelope
    min_points_per_cell: int = 1  # ground returns a cell needs to count as observed
    denoise: bool = True  # weighted 3 x 3 median over observed cells (keeps steps)
    fill_radius: float = 0.25  # gaps up to this far (m) take their neighbours' median; larger are interpolated
    smooth_sigma_height: float = 0.03  # bilateral smoothing: height scale (m); 0 = off
    smooth_sigma_space: float = 0.1  # ... and its distance scale (m)
    foot_prior: bool = True  # box bottoms constrain the filling where no ground fell near a path
    foot_prior_clearance: float = 0.3  # ... at path samples with no observed cell within this (m)
    foot_prior_median: int = 5  # ... after a running median over this many box bottoms (odd)
    pedestrian_check_radius: float = 1.5  # radius (m) around each path where ground returns are counted
    min_ground_points_per_pedestrian: int = 5  # fewer ground returns around a path is an error
    on_missing_lidar: str = "flat"  # no lidar component: flat (ground at the feet) | error
    fallback_size: float = 10.0  # border (m) of the flat fallback grid around the paths
    mesh_stride: int = 1  # terrain.ply uses every n-th grid vertex ...
    mesh_max_vertices: int = 1_000_000  # ... or a coarser stride, for at most this many vertices
    png_max_side: int = 2048  # height.png is downscaled to at most this many pixels per side
    pedestrian_points_margin: float = 0.1  # pedestrian_points.npz: returns inside each pedestrian's box grown by this (m)
    pedestrian_points_clearance: float = 0.05  # ... and at least this high (m) above the box bottom (not the ground)
    max_grid_cells: int = 40_000_000  # refuse a grid of more cells than this (40e6 = 320 MB per layer)
