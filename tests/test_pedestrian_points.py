"""terrain's pedestrian_points.npz: the LiDAR returns inside each pedestrian's box, per frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz, read_parquet
from pacerplus.core.catalogue import PEDESTRIAN_POINTS, TRACKS, read_pedestrian_points
from pacerplus.core.config import load_config, validate
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.terrain.pedpoints import points_in_box


def test_points_in_a_turned_box_with_margin_and_ground_clearance() -> None:
    box = np.array([10.0, 5.0, 1.0, 0.6, 0.4, 2.0, np.pi / 2])  # centre, length, width, height, heading
    pts = np.array([
        [10.0, 5.25, 1.0],  # along the heading (now +y): inside the 0.3 m half-length
        [10.25, 5.0, 1.0],  # across: outside the 0.2 m half-width ...
        [10.27, 5.0, 1.0],  # ... and outside with the 0.05 margin too
        [10.0, 5.0, 0.02],  # 2 cm above the box bottom (z = 0): the ground, left out
        [10.0, 5.0, 0.10],  # 10 cm above it: kept
        [10.0, 5.0, 2.04],  # above the top but within the margin
    ])
    assert points_in_box(pts, box, 0.0, 0.05).tolist() == [True, False, False, False, True, False]
    assert points_in_box(pts, box, 0.06, 0.05).tolist() == [True, True, False, False, True, True]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    from pacerplus.synth.generate import generate_preset

    root = tmp_path_factory.mktemp("pedpoints")
    (segment, _), = generate_preset("tiny", 0, root / "log")
    config = load_config()
    for stage in ("ingest", "terrain"):
        run_stage(StageContext(stage, config, root / "log", root / "run", segment))
    return root / "log", root / "run", segment


def test_terrain_writes_the_returns_on_the_pedestrian_inside_its_boxes(tiny_run) -> None:
    log, run, segment = tiny_run
    path = PEDESTRIAN_POINTS.path(run / segment)
    arrays, meta = read_npz(path)
    validate(meta, str(PEDESTRIAN_POINTS.schema), str(path))
    assert meta["source"] == "lidar" and meta["pedestrians"] == ["ped_0"] and meta["sweeps"] == 20
    pts = read_pedestrian_points(run / segment, "ped_0")
    assert pts is not None and len(pts.xyz) == meta["points_per_pedestrian"]["ped_0"] >= 20 * 20
    tracks = read_parquet(TRACKS.path(run / segment)).to_pydict()
    for f in np.unique(pts.frame_index):
        r = tracks["frame_index"].index(int(f))
        box = np.array([tracks[c][r] for c in ("center_x", "center_y", "center_z", "length", "width", "height", "heading")])
        on = pts.xyz[pts.frame_index == f]
        assert points_in_box(on, box, meta["margin"], meta["ground_clearance"]).all()
        assert (pts.timestamp_micros[pts.frame_index == f] == tracks["timestamp_micros"][r]).all()
    # The returns lie on the body: their spread is a person's (tall, thin), not the ground's.
    assert np.ptp(pts.xyz[:, 2]) > 1.0 and np.ptp(pts.xyz[pts.frame_index == 0, 0]) < 0.8
    assert read_pedestrian_points(run / segment, "nobody").xyz.shape == (0, 3)
