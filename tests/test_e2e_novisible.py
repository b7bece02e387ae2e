"""A pedestrian whose 3D track exists but who is never usable in any camera (issue 8, item 3):
its keypoints job fails with one line naming it and the file, the other pedestrian goes on, and
`pacerplus run` exits 1 with a summary of the failure."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from pacerplus.core.artefacts import read_json, read_npz, write_json, write_npz
from pacerplus.pipeline.cli import main
from pacerplus.core.config import load_config
from pacerplus.io.waymo.testing import write_test_log
from pacerplus.stages.evaluate.inputs import left_out_pedestrians
from pacerplus.stages.keypoints.stage import choose_cameras, why_never_usable

SEG = "seg_nv"
MIN_BOX_HEIGHT = load_config(None)["keypoints"]["min_box_height"]


def _shrink_boxes(log: Path, camera_object_id: str, height_px: float) -> None:
    """Give every camera box of one object the height `height_px` (below keypoints.min_box_height)."""
    path = log / "camera_box" / f"{SEG}.parquet"
    table = pq.read_table(path)
    col = "[CameraBoxComponent].box.size.y"
    ids = table.column("key.camera_object_id").to_pylist()
    assert camera_object_id in ids
    values = [height_px if i == camera_object_id else v for i, v in zip(ids, table.column(col).to_pylist())]
    pq.write_table(table.set_column(table.schema.get_field_index(col), col, pa.array(values, pa.float64())), path)


def _run(log: Path, out: Path, *extra: str, timeout: int = 900) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="osmesa")
    return subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(out), "--cores", "2", *extra],
                          capture_output=True, text=True, timeout=timeout, env=env)


@pytest.fixture(scope="module")
def log_with_an_invisible_pedestrian(tmp_path_factory) -> Path:
    log = tmp_path_factory.mktemp("novisible") / "log"
    write_test_log(log, segment=SEG, n_frames=10, n_pedestrians=2, seed=1)
    _shrink_boxes(log, "cam_ped_01", 5.0)
    return log


def _assert_failure_summary(proc: subprocess.CompletedProcess) -> None:
    assert proc.returncode == 1, proc.stderr[-3000:]
    err = proc.stderr
    assert "1 job(s) failed" in err, err[-3000:]
    assert "keypoints (segment=seg_nv, pedestrian=ped_01)" in err
    lines = [line for line in err.splitlines() if "pedestrian ped_01: no usable camera frame" in line]
    assert lines, err[-3000:]
    assert "ingest/boxes2d.parquet" in lines[0] and "in 9 track frames" in lines[0]
    assert f"9 with boxes shorter than keypoints.min_box_height={MIN_BOX_HEIGHT:g} px" in lines[0]


def test_reasons_count_each_track_frame_once() -> None:
    sizes = {1: (100, 80), 2: (100, 80)}
    boxes = {  # frame 0: small in cam 1, outside cam 2's image; frame 1: small; frame 2: NaN; frame 3: none
        "frame_index": np.array([0, 0, 1, 2]), "camera_name": np.array([1, 2, 1, 1]),
        "center_u": np.array([50.0, 500.0, 50.0, np.nan]), "center_v": np.array([40.0, 40.0, 40.0, 40.0]),
        "width_px": np.array([5.0, 20.0, 5.0, 5.0]), "height_px": np.array([10.0, 40.0, 10.0, 40.0]),
    }
    assert choose_cameras(boxes, sizes, 24.0) == {}
    reason = why_never_usable(boxes, np.arange(4), sizes, 24.0)
    assert reason == ("1 with boxes shorter than keypoints.min_box_height=24 px, "
                      "1 with boxes outside every image or from an unknown camera, 2 with no camera box")


def test_evaluate_names_the_pedestrians_it_could_not_score(tmp_path: Path) -> None:
    seg = tmp_path / SEG
    write_json(seg / "ingest" / "segment.json", {"pedestrians": ["a", "b", "c", "d"]})
    for ped, stages in {"a": ("ingest", "keypoints"), "b": ("ingest",), "c": ()}.items():
        for stage in stages:
            (seg / stage / ped).mkdir(parents=True)
            (seg / stage / ped / {"ingest": "track.json", "keypoints": "keypoints.npz"}[stage]).write_text("x")
    assert left_out_pedestrians(seg, ["d"]) == {
        "a": f"no pose3d/a/reference.npz; see logs/{SEG}/pose3d/a.log",
        "b": f"no keypoints/b/keypoints.npz; see logs/{SEG}/keypoints/b.log",
        "c": f"no ingest/c/track.json; see logs/{SEG}/ingest/c.log",
    }
    assert left_out_pedestrians(seg, ["d"], only=["b", "d"]) == {"b": f"no keypoints/b/keypoints.npz; see logs/{SEG}/keypoints/b.log"}
    assert left_out_pedestrians(tmp_path / "no_such_segment", []) == {}


def test_invisible_pedestrian_fails_alone_until_pose3d(log_with_an_invisible_pedestrian: Path, tmp_path: Path,
                                                       capsys: pytest.CaptureFixture) -> None:
    run_dir = tmp_path / "run"
    proc = _run(log_with_an_invisible_pedestrian, run_dir, "--until", "pose3d")
    _assert_failure_summary(proc)
    seg = run_dir / SEG
    assert read_json(seg / "ingest" / "segment.json")["pedestrians"] == ["ped_00", "ped_01"]
    assert (seg / "ingest" / "ped_01" / "track.json").exists()  # the 3D track itself is fine
    assert not (seg / "keypoints" / "ped_01").exists() and not (seg / "pose3d" / "ped_01").exists()
    kp, meta = read_npz(seg / "keypoints" / "ped_00" / "keypoints.npz")
    assert meta["frames_seen"] >= 1 and (kp["camera"] >= 0).sum() == meta["frames_seen"]
    ref, ref_meta = read_npz(seg / "pose3d" / "ped_00" / "reference.npz")
    assert ref_meta["frames_with_pose"] >= 1 and np.isfinite(ref["root_pos"]).all()
    log_text = (run_dir / "logs" / SEG / "keypoints" / "ped_01.log").read_text()
    assert "pedestrian ped_01: no usable camera frame" in log_text

    # pose3d refuses a keypoints file in which the pedestrian is never seen (no garbage reference).
    ped_01_frames = {k: v[1:] for k, v in kp.items()}  # ped_01 appears from frame 1 on
    unseen = {**ped_01_frames, "camera": np.full(9, -1, np.int8), "conf": np.zeros_like(ped_01_frames["conf"])}
    unseen = {k: (np.full_like(v, np.nan) if k in ("uv", "joints3d", "landmarks3d") else v) for k, v in unseen.items()}
    write_npz(seg / "keypoints" / "ped_01" / "keypoints.npz", meta={**meta, "pedestrian": "ped_01", "frames_seen": 0}, **unseen)
    rc = main(["stage", "pose3d", "--log", str(log_with_an_invisible_pedestrian), "--run", str(run_dir),
               "--segment", SEG, "--pedestrian", "ped_01"])
    err = capsys.readouterr().err
    assert rc == 3 and "pedestrian ped_01: seen in no camera" in err and "keypoints/ped_01/keypoints.npz" in err, err
    assert not (seg / "pose3d" / "ped_01" / "reference.npz").exists()


@pytest.mark.slow
def test_invisible_pedestrian_fails_alone_and_the_other_is_evaluated(log_with_an_invisible_pedestrian: Path,
                                                                      tmp_path: Path) -> None:
    run_dir = tmp_path / "run"
    proc = _run(log_with_an_invisible_pedestrian, run_dir)
    _assert_failure_summary(proc)
    seg = run_dir / SEG
    assert (seg / "simulate" / "ped_00" / "masked" / "sim.npz").exists()
    assert not (seg / "masks" / "ped_01").exists() and not (seg / "simulate" / "ped_01").exists()
    summary = read_json(seg / "evaluate" / "evaluate.json")
    assert list(summary["pedestrians"]) == ["ped_00"]
    why = "no keypoints/ped_01/keypoints.npz; see logs/seg_nv/keypoints/ped_01.log"
    assert summary["pedestrians_left_out"] == {"ped_01": why}
    assert f"Not evaluated: ped_01 ({why})" in (seg / "evaluate" / "table.md").read_text()
    metrics = pq.read_table(seg / "evaluate" / "metrics.parquet")
    assert set(metrics.column("pedestrian").to_pylist()) == {"ped_00"}
    assert (seg / "report" / "index.html").exists()
    assert f"{SEG}/evaluate/table.md" in proc.stdout
