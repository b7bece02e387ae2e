"""The terrain stage: read the pedestrians' paths and the LiDAR sweeps around them -> the ground
(`terrain_from_points`, pure, in build.py; or the flat fallback) -> write HEIGHT_PNG, TERRAIN_PLY,
TERRAIN_JSON and HEIGHTGRID (last: the job's done file). docs/stages/terrain.md."""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from typing import Any

import numpy as np

from pacerplus.core.artefacts import provenance, read_parquet, write_json
from pacerplus.core.catalogue import (EGO_POSES, HEIGHT_PNG, HEIGHTGRID, PEDESTRIAN_POINTS, SEGMENT, TERRAIN_JSON,
                                      TERRAIN_PLY, TRACKS, read_segment)
from pacerplus.core.config import validate
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.settings import RunSettings
from pacerplus.core.stage import StageContext
from pacerplus.stages.terrain.accumulate import accumulate
from pacerplus.stages.terrain.build import corridor_samples, terrain_from_points
from pacerplus.stages.terrain.extent import check_grid_extent
from pacerplus.stages.terrain.export import mesh_stride, write_height_png, write_mesh_ply
from pacerplus.stages.terrain.fallback import feet_height, flat_terrain
from pacerplus.stages.terrain import pedpoints
from pacerplus.stages.terrain.inputs import PedestrianTracks, has_lidar, iter_sweeps, lidar_path, read_tracks
from pacerplus.stages.terrain.settings import TerrainSettings

LOG = logging.getLogger(__name__)
METHOD = ("open3d voxel + statistical outliers + normal tilt, morphological lower envelope, per-cell median, "
          "step-aware hole filling, pedestrian foot-height prior (docs/stages/terrain.md)")
WORLD_FRAME = "Waymo world frame of the segment minus origin_shift (ingest/segment.json), z up, metres"
FILES = (HEIGHTGRID, HEIGHT_PNG, TERRAIN_PLY, TERRAIN_JSON, PEDESTRIAN_POINTS)  # as terrain.json lists them


def _lidar_terrain(ctx: StageContext, tracks: PedestrianTracks, s: TerrainSettings,
                   on_body: pedpoints.PedestrianPoints | None = None) -> tuple[HeightGrid, dict[str, Any]]:
    paths = tracks.feet_paths()
    samples = corridor_samples(paths, s)
    sweeps = iter_sweeps(ctx.log_dir, ctx.segment, tracks.origin_shift)
    if on_body is not None:
        sweeps = on_body.watch(sweeps)
    points, acc = accumulate(sweeps, samples, s.corridor_radius, s.box_margin, s.max_range)
    if acc.frames == 0:
        raise InputError(f"{lidar_path(ctx.log_dir, ctx.segment)}: no LiDAR frame decoded for segment {ctx.segment}")
    result = terrain_from_points(points, paths, s, source=str(lidar_path(ctx.log_dir, ctx.segment)))
    return result.grid, {"source": "lidar", "fallback_reason": None, "points": asdict(acc), **result.summary()}


def _fallback_terrain(ctx: StageContext, tracks: PedestrianTracks, s: TerrainSettings) -> tuple[HeightGrid, dict[str, Any]]:
    path = lidar_path(ctx.log_dir, ctx.segment)
    reason = f"{path}: no LiDAR returns for segment {ctx.segment}"
    if s.on_missing_lidar == "error":
        raise InputError(f"{reason} (terrain.on_missing_lidar is 'error'; set it to 'flat' for a flat ground)")
    z = feet_height(tracks.foot_z)
    LOG.warning("%s: terrain falls back to flat ground at the pedestrians' feet, z = %.3f m", reason, z)
    grid = flat_terrain(tracks.paths, tracks.foot_z, s)
    return grid, {"source": "flat_fallback", "fallback_reason": reason, "fallback_height": z, "observed_fraction": 0.0}


def _no_pedestrians(ctx: StageContext, s: TerrainSettings) -> tuple[PedestrianTracks, HeightGrid, dict[str, Any]] | None:
    """A segment whose ingest lists no pedestrian is an empty result, not a failure: a flat
    placeholder of fallback_size at the first ego position (nothing is simulated on it)."""
    segment = read_segment(ctx.segment_dir)
    if segment.get("pedestrians"):
        return None
    ego = read_parquet(ctx.path(EGO_POSES), ["x", "y", "z"])
    x, y, z = (float(ego.column(c)[0].as_py()) for c in ("x", "y", "z"))
    reason = f"{ctx.path(SEGMENT)}: segment {ctx.segment} has no pedestrians"
    LOG.warning("%s: terrain is a flat placeholder at the first ego position", reason)
    tracks = PedestrianTracks({}, {}, np.asarray(segment["origin_shift"], float), str(ctx.path(TRACKS)))
    grid = HeightGrid.flat((x, y), s.fallback_size, s.cell_size, z)
    grid = HeightGrid(grid.origin, grid.cell, grid.heights, np.zeros(grid.shape, bool))
    return tracks, grid, {"source": "flat_fallback", "fallback_reason": reason, "fallback_height": z,
                          "method": "flat placeholder at the first ego position (the segment has no pedestrians)",
                          "observed_fraction": 0.0}


def build(ctx: StageContext, s: TerrainSettings, on_body: pedpoints.PedestrianPoints | None = None
          ) -> tuple[PedestrianTracks, HeightGrid, dict[str, Any]]:
    """Read the pedestrians' paths (and the LiDAR sweeps) and build the grid and its summary;
    `on_body` (when given) collects the returns on the pedestrians from the same sweeps."""
    empty = _no_pedestrians(ctx, s)
    if empty is not None:
        return empty
    tracks = read_tracks(ctx.segment_dir, only=list(ctx.settings(RunSettings, "run").pedestrians))
    lidar = has_lidar(ctx.log_dir, ctx.segment)
    pad = s.corridor_radius + s.grid_margin if lidar else s.fallback_size
    check_grid_extent(tracks.paths, pad, s.cell_size, s.max_grid_cells, tracks.source)
    if lidar:
        grid, summary = _lidar_terrain(ctx, tracks, s, on_body)
    else:
        grid, summary = _fallback_terrain(ctx, tracks, s)
    return tracks, grid, summary


def _pedestrian_ids(ctx: StageContext) -> list[str]:
    """The segment's pedestrians (those of run.pedestrians when it names some), sorted."""
    ids = [str(p) for p in read_segment(ctx.segment_dir).get("pedestrians", [])]
    only = set(ctx.settings(RunSettings, "run").pedestrians)
    return sorted(p for p in ids if not only or p in only)


def run(ctx: StageContext) -> None:
    """Build the segment's terrain from its LiDAR (or the flat fallback) and write the five artefacts."""
    started = time.perf_counter()
    s = ctx.settings(TerrainSettings)
    ids = _pedestrian_ids(ctx)
    on_body = (pedpoints.collector(ctx, ids, s.pedestrian_points_margin, s.pedestrian_points_clearance)
               if ids and has_lidar(ctx.log_dir, ctx.segment) else None)
    tracks, grid, summary = build(ctx, s, on_body)
    if on_body is not None and on_body.sweeps == 0:
        on_body = None
    summary = {**summary, "pedestrian_points": pedpoints.write(
        ctx, on_body, ids, tracks.origin_shift.tolist(), provenance(ctx.config), WORLD_FRAME,
        s.pedestrian_points_margin, s.pedestrian_points_clearance)}
    write(ctx, s, tracks, grid, summary)
    LOG.info("terrain %s: %s grid %s in %.1f s", ctx.segment, summary["source"], grid.shape, time.perf_counter() - started)


def write(ctx: StageContext, s: TerrainSettings, tracks: PedestrianTracks, grid: HeightGrid, summary: dict[str, Any]) -> None:
    """The grid with its metadata, height.png, the mesh, terrain.json and (last) the grid file."""
    prov = provenance(ctx.config)
    grid_meta = {**prov, "segment": ctx.segment, "source": summary["source"], "world_frame": WORLD_FRAME,
                 "origin_shift": tracks.origin_shift.tolist()}
    grid = HeightGrid(grid.origin, grid.cell, grid.heights, grid.observed, meta=grid_meta)
    validate({**grid_meta, "origin": list(grid.origin), "cell": grid.cell},
             str(HEIGHTGRID.schema), str(ctx.path(HEIGHTGRID)))
    write_height_png(ctx.path(HEIGHT_PNG), grid, s.png_max_side)
    stride = mesh_stride(grid.shape, s.mesh_stride, s.mesh_max_vertices)
    write_mesh_ply(ctx.path(TERRAIN_PLY), grid, stride)
    x0, x1, y0, y1 = grid.extent
    meta = {
        **prov,
        "segment": ctx.segment,
        "world_frame": WORLD_FRAME,
        "origin_shift": tracks.origin_shift.tolist(),
        "method": METHOD if summary["source"] == "lidar" else "flat ground at the median foot height (no LiDAR)",
        "grid": {"origin": list(grid.origin), "cell": grid.cell, "shape": list(grid.shape), "extent": [x0, x1, y0, y1]},
        "height_range": [float(grid.heights.min()), float(grid.heights.max())],
        "pedestrians": sorted(tracks.paths),
        "settings": asdict(s),
        "files": [a.name for a in FILES],
        "mesh_stride": stride,
        **summary,
    }
    write_json(ctx.path(TERRAIN_JSON), meta, schema=TERRAIN_JSON.schema)
    # heightgrid.npz last: it is the Snakefile's output, so its presence means the stage finished.
    grid.save(ctx.path(HEIGHTGRID))
