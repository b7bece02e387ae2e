"""The keypoints stage end to end on a small Waymo-format log (the io engineer's test log)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.core.config import load_config, validate
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.io.waymo.testing import write_test_log


@pytest.fixture(scope="module")
def ingested(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str, dict]:
    root = tmp_path_factory.mktemp("kp_stage")
    log = write_test_log(root / "log", n_frames=6, n_pedestrians=2, image_size=(320, 240), seed=3)
    config = load_config(overrides={"keypoints": {"min_box_height": 8, "overlays": 2, "threads": 1}})
    run_stage(StageContext("ingest", config, root / "log", root / "run", log.segment))
    return root / "log", root / "run", log.segment, config


def _run_keypoints(ingested: tuple[Path, Path, str, dict], ped: str) -> Path:
    log_dir, run_dir, segment, config = ingested
    run_stage(StageContext("keypoints", config, log_dir, run_dir, segment, pedestrian=ped))
    return run_dir / segment / "keypoints" / ped


def test_keypoints_stage_writes_arrays_overlays_and_schema_meta(ingested) -> None:
    out = _run_keypoints(ingested, "ped_01")
    arrays, meta = read_npz(out / "keypoints.npz")
    validate(meta, "artefacts/keypoints.schema.json", "keypoints.npz")
    F = meta["frames"]
    assert F == len(arrays["timestamp_micros"]) >= 1
    assert arrays["uv"].shape == (F, 24, 2) and arrays["conf"].shape == (F, 24)
    assert arrays["landmarks3d"].shape == (F, 33, 3) and arrays["joints3d"].shape == (F, 24, 3)
    seen = arrays["camera"] >= 0
    assert seen.sum() == meta["frames_seen"] >= 1
    assert np.all(arrays["conf"][~seen] == 0) and np.isnan(arrays["uv"][~seen]).all()
    assert np.isfinite(arrays["uv"][seen]).all() and ((arrays["conf"] >= 0) & (arrays["conf"] <= 1)).all()
    # Seen frames: keypoints are mapped back near the box (within the crop window).
    box = arrays["box"][seen]
    h = box[:, 3] - box[:, 1]
    cu, cv = (box[:, 0] + box[:, 2]) / 2, (box[:, 1] + box[:, 3]) / 2
    assert (np.abs(arrays["uv"][seen, :, 1] - cv[:, None]) <= h[:, None]).all()
    assert (np.abs(arrays["uv"][seen, :, 0] - cu[:, None]) <= h[:, None]).all()
    overlays = sorted(out.glob("overlay_*.png"))
    assert 1 <= len(overlays) <= 2


def test_keypoints_stage_is_deterministic(ingested) -> None:
    out = _run_keypoints(ingested, "ped_00")
    first = (out / "keypoints.npz").read_bytes()
    out = _run_keypoints(ingested, "ped_00")
    assert (out / "keypoints.npz").read_bytes() == first


def test_joints_outside_the_image_get_zero_confidence() -> None:
    from pacerplus.stages.keypoints.predict import Keypoints
    from pacerplus.stages.keypoints.stage import outside_image_unseen

    uv = np.full((2, 24, 2), 50.0)
    uv[0, 3] = [-5.0, 50.0]  # left of frame 0's image
    uv[1, 7] = [50.0, 120.0]  # below frame 1's 100-row image
    kp = Keypoints(uv=uv, conf=np.full((2, 24), 0.9), landmarks_uv=uv[:, :5], landmarks_conf=np.full((2, 5), 0.9),
                   landmarks3d=None, joints3d=None, crops=[])
    out = outside_image_unseen(kp, [(200, 100), (200, 100)])
    assert out.conf[0, 3] == 0 and out.conf[1, 7] == 0 and out.landmarks_conf[0, 3] == 0
    assert (out.conf > 0).sum() == 46 and (out.landmarks_conf > 0).sum() == 9
