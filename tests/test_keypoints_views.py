"""keypoints.cameras=all: every usable camera's view beside the unchanged best-view arrays."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.core.config import load_config, validate
from pacerplus.core.stage import StageContext
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.keypoints.stage import choose_cameras, other_views


def _boxes(rows: list[tuple[int, int, float, float, float, float]]) -> dict[str, np.ndarray]:
    keys = ("frame_index", "camera_name", "center_u", "center_v", "width_px", "height_px")
    return {k: np.array([r[i] for r in rows], float) for i, k in enumerate(keys)}


def test_other_views_keep_tall_enough_boxes_mostly_inside_their_image() -> None:
    sizes = {1: (200, 100), 2: (200, 100), 3: (200, 100), 4: (200, 100)}
    boxes = _boxes([
        (0, 1, 100, 50, 20, 60),  # best: the largest box
        (0, 2, 100, 50, 10, 30),  # inside, tall enough: kept
        (0, 3, 200, 50, 20, 60),  # half outside (share 0.5): kept at min_share 0.5 ...
        (0, 4, 100, 50, 10, 10),  # too short
        (1, 2, 100, 50, 10, 30),  # frame 1: the only view is the best one
    ])
    best = choose_cameras(boxes, sizes, 20)
    assert {fi: cam for fi, (cam, _) in best.items()} == {0: 1, 1: 2}
    views = other_views(boxes, sizes, 20, 0.5, best)
    assert {fi: [c for c, _ in v] for fi, v in views.items()} == {0: [2, 3]}
    assert [c for c, _ in other_views(boxes, sizes, 20, 0.6, best)[0]] == [2]  # ... not at 0.6
    np.testing.assert_allclose(views[0][0][1], [95, 35, 105, 65])


@pytest.fixture(scope="module")
def three_cameras(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    root = tmp_path_factory.mktemp("kp_views")
    log = write_test_log(root / "log", n_frames=6, n_pedestrians=1, image_size=(320, 240), seed=3, cameras=(1, 2, 3))
    run_stage(StageContext("ingest", load_config(), root / "log", root / "run", log.segment))
    return root / "log", root / "run", log.segment


def _keypoints(three_cameras, cameras: str, out: str) -> tuple[dict, dict]:
    log, run, segment = three_cameras
    config = load_config(overrides={"keypoints": {"min_box_height": 8, "threads": 1, "overlays": 1, "cameras": cameras}})
    run_dir = run.parent / out
    if not (run_dir / segment / "ingest").exists():
        import shutil

        shutil.copytree(run / segment / "ingest", run_dir / segment / "ingest")
    run_stage(StageContext("keypoints", config, log, run_dir, segment, pedestrian="ped_00"))
    return read_npz(run_dir / segment / "keypoints" / "ped_00" / "keypoints.npz")


def test_cameras_all_adds_every_view_and_keeps_the_best_view_arrays(three_cameras) -> None:
    best, best_meta = _keypoints(three_cameras, "best", "run_best")
    every, meta = _keypoints(three_cameras, "all", "run_all")
    validate(meta, "artefacts/keypoints.schema.json", "keypoints.npz")
    assert not any(k.startswith("view_") for k in best) and "cameras" not in best_meta
    for k, v in best.items():  # the per-frame arrays are byte-for-byte those of cameras=best
        np.testing.assert_array_equal(every[k], v)
    seen = np.flatnonzero(best["camera"] >= 0)
    V = meta["views"]
    assert V == 3 * len(seen) == len(every["view_row"]) and meta["views_bad_image"] == 0
    assert every["view_uv"].shape == (V, 24, 2) and every["view_conf"].shape == (V, 24)
    assert every["view_box"].shape == (V, 4) and every["view_joints3d"].shape == (V, 24, 3)
    # Ordered by frame, then camera; each seen frame has cameras 1, 2, 3, the best one flagged.
    assert every["view_row"].tolist() == np.repeat(seen, 3).tolist()
    assert every["view_camera"].tolist() == [1, 2, 3] * len(seen)
    b = every["view_best"]
    assert b.sum() == len(seen) and (every["view_camera"][b] == best["camera"][seen]).all()
    np.testing.assert_array_equal(every["view_uv"][b], best["uv"][seen])
    np.testing.assert_array_equal(every["view_conf"][b], best["conf"][seen])
    # The test log's cameras share one image and box: the other views see the same keypoints.
    np.testing.assert_allclose(every["view_uv"][~b], np.repeat(best["uv"][seen], 2, axis=0), atol=1e-3)
