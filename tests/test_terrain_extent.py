"""The terrain grid is bounded: a box 1 km off (dropped by ingest) leaves the grid as it was, and a
path that would need more than terrain.max_grid_cells is refused in one line before any allocation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.core.errors import EXIT_INPUT, InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.stages.terrain.extent import check_grid_extent, grid_cells

SEG = "seg_extent"
COL = "[LiDARBoxComponent].box.center.x"


def _log(root: Path, moved_by: float | None = None) -> Path:
    write_test_log(root, segment=SEG, n_frames=10, n_pedestrians=2, seed=4, lidar=False)
    if moved_by is not None:  # ped_00's box in frame 4
        path = root / "lidar_box" / f"{SEG}.parquet"
        table = pq.read_table(path)
        rows = [i for i, p in enumerate(table.column("key.laser_object_id").to_pylist()) if p == "ped_00"]
        xs = table.column(COL).to_pylist()
        xs[rows[4]] += moved_by
        pq.write_table(table.set_column(table.schema.get_field_index(COL), COL, pa.array(xs, pa.float64())), path)
    return root


def _terrain(root: Path, run: Path, **ingest) -> HeightGrid:
    config = load_config(overrides={"ingest": ingest} if ingest else None)
    run_stage(StageContext("ingest", config, root, run, SEG))
    run_stage(StageContext("terrain", config, root, run, SEG))
    return HeightGrid.load(run / SEG / "terrain" / "heightgrid.npz")


def test_a_box_1km_off_leaves_the_grid_as_it_was(tmp_path):
    clean = _terrain(_log(tmp_path / "clean"), tmp_path / "run_clean")
    jumped = _terrain(_log(tmp_path / "jump", 1000.0), tmp_path / "run_jump")
    assert jumped.heights.shape == clean.heights.shape and jumped.origin == clean.origin
    # Before ingest dropped it the box grew the grid ~100x; kept on purpose, terrain refuses it:
    with pytest.raises(InputError, match=r"tracks.parquet: the pedestrians' paths need a terrain grid of 19516 x "
                                         r"6348 cells \(975.8 m x 317.4 m at terrain.cell_size=0.05 m\), more than "
                                         r"terrain.max_grid_cells=40000000; the path farthest out is pedestrian ped_00"):
        _terrain(_log(tmp_path / "kept", 1000.0), tmp_path / "run_kept", max_box_range=1e4, max_box_speed=1e5)


def test_a_centre_of_1e15_is_refused_in_one_line_before_allocating(tmp_path, capsys):
    root = _log(tmp_path / "log", 1e15)
    config = load_config(overrides={"ingest": {"max_box_range": 1e18, "max_box_speed": 1e18}})
    run_stage(StageContext("ingest", config, root, tmp_path / "run", SEG))
    user = tmp_path / "user.yaml"
    user.write_text("ingest: {max_box_range: 1.0e+18, max_box_speed: 1.0e+18}\n")
    rc = main(["stage", "terrain", "--log", str(root), "--run", str(tmp_path / "run"), "--segment", SEG,
               "--config", str(user)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == EXIT_INPUT
    assert "tracks.parquet: the pedestrians' paths need a terrain grid of " in err[-1]
    assert "more than terrain.max_grid_cells=40000000; the path farthest out is pedestrian ped_00 (x " in err[-1]
    assert not (tmp_path / "run" / SEG / "terrain" / "heightgrid.npz").exists()


def test_check_grid_extent():
    paths = {"a": np.array([[0.0, 0.0], [1.0, 0.5]]), "b": np.array([[0.5, 0.0], [2.0, 1.0]])}
    assert grid_cells(paths, 0.5, 0.05) == (61, 41)
    check_grid_extent(paths, 0.5, 0.05, 61 * 41, "tracks")
    with pytest.raises(InputError, match=r"^tracks: the pedestrians' paths need a terrain grid of 61 x 41 cells "
                                         r"\(3 m x 2 m at terrain.cell_size=0.05 m\), more than "
                                         r"terrain.max_grid_cells=2000; the path farthest out is pedestrian b "):
        check_grid_extent(paths, 0.5, 0.05, 2000, "tracks")


def test_a_label_row_at_no_frame_leaves_the_lidar_terrain_as_it_was(tmp_path):
    grids = {}
    for name in ("clean", "off_frame"):
        root = tmp_path / name
        write_test_log(root, segment=SEG, n_frames=10, n_pedestrians=2, seed=4)
        if name == "off_frame":  # the parked car's box in frame 3 one microsecond off
            path = root / "lidar_box" / f"{SEG}.parquet"
            table = pq.read_table(path)
            col = "key.frame_timestamp_micros"
            stamps = table.column(col).to_pylist()
            i = [j for j, p in enumerate(table.column("key.laser_object_id").to_pylist()) if p == "car_00"][3]
            stamps[i] += 1
            pq.write_table(table.set_column(table.schema.get_field_index(col), col, pa.array(stamps, pa.int64())), path)
        grids[name] = _terrain(root, tmp_path / f"run_{name}")
    assert grids["off_frame"].origin == grids["clean"].origin
    np.testing.assert_array_equal(grids["off_frame"].heights, grids["clean"].heights)
