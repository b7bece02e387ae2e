"""The terrain stage end to end on a small Waymo-format log: artefacts, determinism, the no-LiDAR fallback."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.core.config import load_config, validate
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log

SEGMENT = "test_segment_0000"
FILES = ("heightgrid.npz", "height.png", "terrain.ply", "terrain.json", "pedestrian_points.npz")


def _ctx(name: str, log: Path, run: Path, overrides: dict | None = None) -> StageContext:
    return StageContext(name=name, config=load_config(overrides=overrides), log_dir=log, run_dir=run, segment=SEGMENT)


@pytest.fixture(scope="module")
def ingested(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    root = tmp_path_factory.mktemp("terrain_stage")
    log, run = root / "log", root / "run"
    write_test_log(log, segment=SEGMENT, n_frames=10, lidar_shape=(32, 360), seed=4)
    run_stage(_ctx("ingest", log, run))
    return log, run


def test_stage_writes_its_artefacts(ingested: tuple[Path, Path]) -> None:
    log, run = ingested
    run_stage(_ctx("terrain", log, run))
    out = run / SEGMENT / "terrain"
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    meta = json.loads((out / "terrain.json").read_text())
    validate(meta, "artefacts/terrain.schema.json", "terrain.json")
    assert meta["source"] == "lidar" and meta["fallback_reason"] is None
    assert meta["points"]["frames"] == 10 and meta["ground"]["ground"] > 1000
    grid = HeightGrid.load(out / "heightgrid.npz")
    assert grid.cell == pytest.approx(0.05)
    assert grid.observed is not None and 0.05 < grid.observed.mean() < 1.0
    # The test log's ground is the plane z = 0 of the Waymo world (no z shift).
    assert np.abs(grid.heights[grid.observed]).max() < 0.02
    segment = json.loads((run / SEGMENT / "ingest" / "segment.json").read_text())
    assert meta["origin_shift"] == segment["origin_shift"]
    _, npz_meta = read_npz(out / "heightgrid.npz")
    validate(npz_meta, "artefacts/terrain_heightgrid.schema.json", "heightgrid.npz")
    assert (out / "height.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    import imageio.v3 as iio

    img = iio.imread(out / "height.png")  # decodes to a picture with content, not a blank canvas
    assert img.ndim == 3 and min(img.shape[:2]) > 100
    assert img[..., :3].std() > 10 and len(np.unique(img[..., :3].reshape(-1, 3), axis=0)) > 20
    assert (out / "terrain.ply").read_bytes().startswith(b"ply\nformat binary_little_endian")
    for pid in segment["pedestrians"]:  # every pedestrian's path lies on the grid
        assert pid in meta["ground_points_per_pedestrian"]


def test_stage_is_byte_identical_on_rerun(ingested: tuple[Path, Path], tmp_path: Path) -> None:
    log, run = ingested
    run_stage(_ctx("terrain", log, run))
    first = {f: (run / SEGMENT / "terrain" / f).read_bytes() for f in FILES}
    run_stage(_ctx("terrain", log, run))
    assert {f: (run / SEGMENT / "terrain" / f).read_bytes() for f in FILES} == first


def test_no_lidar_falls_back_to_flat_ground_at_the_feet(ingested: tuple[Path, Path], tmp_path: Path) -> None:
    log, run = ingested
    bare = tmp_path / "log"
    shutil.copytree(log, bare, ignore=shutil.ignore_patterns("lidar"))
    run2 = tmp_path / "run"
    shutil.copytree(run / SEGMENT / "ingest", run2 / SEGMENT / "ingest")
    run_stage(_ctx("terrain", bare, run2))
    meta = json.loads((run2 / SEGMENT / "terrain" / "terrain.json").read_text())
    assert meta["source"] == "flat_fallback"
    assert "no LiDAR" in meta["fallback_reason"] and "lidar" in meta["fallback_reason"]
    grid = HeightGrid.load(run2 / SEGMENT / "terrain" / "heightgrid.npz")
    assert not grid.observed.any()
    # The test log's boxes are 1.8 m tall, centred 0.9 m up: feet at z = 0.
    assert np.allclose(grid.heights, meta["fallback_height"]) and abs(meta["fallback_height"]) < 1e-6
    with pytest.raises(InputError, match=r"lidar.*no LiDAR returns.*on_missing_lidar"):
        run_stage(_ctx("terrain", bare, run2, {"terrain": {"on_missing_lidar": "error"}}))


def test_missing_ingest_output_is_a_named_error(ingested: tuple[Path, Path], tmp_path: Path) -> None:
    log, _ = ingested
    with pytest.raises(InputError, match=r"segment\.json"):
        run_stage(_ctx("terrain", log, tmp_path / "empty_run"))


def test_mesh_stride_caps_the_vertex_count() -> None:
    from pacerplus.stages.terrain.export import grid_mesh, mesh_stride

    assert mesh_stride((100, 100), 1, 10_000) == 1
    stride = mesh_stride((1000, 3000), 1, 100_000)
    assert stride == 6 and (-(-1000 // 6)) * (-(-3000 // 6)) <= 100_000 < (-(-1000 // 5)) * (-(-3000 // 5))
    grid = HeightGrid((0.0, 0.0), 0.05, np.arange(12.0).reshape(3, 4))
    mesh = grid_mesh(grid, 1)
    assert len(mesh.vertices) == 12 and len(mesh.triangles) == 2 * 2 * 3
    assert np.allclose(np.asarray(mesh.vertices)[:, 2], np.arange(12.0))
