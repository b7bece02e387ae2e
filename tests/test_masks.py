"""The masks stage: thresholds, hysteresis, run lengths, whole-body frames, edits, artefacts."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.masks.settings import MaskEdit, MasksSettings
from pacerplus.stages.masks.stage import (
    body_parts,
    compute_mask,
    joint_names,
    parse_edit,
)

CFG = MasksSettings(threshold_on=0.5, threshold_off=0.3, whole_body_fraction=1.0, min_run_frames=3, fill_gap_frames=0)
T30 = np.arange(60) / 30.0


def test_hysteresis_keeps_joint_between_thresholds() -> None:
    conf = np.full((10, 24), 0.9)
    conf[:, 5] = [0.1, 0.6, 0.4, 0.4, 0.35, 0.2, 0.4, 0.45, 0.55, 0.4]
    mask = compute_mask(conf, T30[:10], MasksSettings(0.5, 0.3, 1.0, 1, 0))
    # enters at 0.6, stays through 0.4/0.35, leaves at 0.2, stays out at 0.4/0.45, re-enters at 0.55
    assert mask[:, 5].tolist() == [0, 1, 1, 1, 1, 0, 0, 0, 1, 1]
    assert mask[:, 0].all()


def test_whole_body_frames_and_partial_frames() -> None:
    conf = np.full((20, 24), 0.9)
    conf[10:, 2] = 0.0  # knee hidden in the second half
    mask = compute_mask(conf, T30[:20], CFG)
    assert mask[:10].all()
    assert not mask[10:, 2].any() and mask[10:, [0, 1, 3]].all()
    # with a looser whole-body rule the one missing joint is tracked too
    loose = MasksSettings(0.5, 0.3, 0.9, 3, 0)
    assert compute_mask(conf, T30[:20], loose).all()


def test_min_run_length_drops_short_runs_and_gap_fill() -> None:
    conf = np.zeros((30, 24))
    conf[:, 0] = 0.9
    conf[5:7, 1] = 0.9  # 2-frame run: dropped
    conf[10:20, 1] = 0.9  # kept
    conf[21:30, 1] = 0.9  # 1-frame gap at 20
    mask = compute_mask(conf, T30[:30], CFG)
    assert not mask[5:7, 1].any()
    assert mask[10:20, 1].all() and not mask[20, 1] and mask[21:, 1].all()
    filled = compute_mask(conf, T30[:30], MasksSettings(0.5, 0.3, 1.0, 3, 2))
    assert filled[10:30, 1].all()


def test_never_seen_joint_is_zero_and_nan_is_untrusted() -> None:
    conf = np.full((15, 24), 0.9)
    conf[:, 23] = 0.49
    conf[3, 4] = np.nan
    mask = compute_mask(conf, T30[:15], MasksSettings(0.5, 0.3, 1.0, 1, 0))
    assert not mask[:, 23].any()
    assert not mask[3, 4] and mask[4, 4]


def test_edits_force_and_drop_parts_in_windows() -> None:
    conf = np.full((60, 24), 0.9)
    conf[:, joint_names().index("L_Wrist")] = 0.0
    edits = (
        MaskEdit("lower", "drop", 0.5, 1.0),
        MaskEdit("left_arm", "force", None, None),
    )
    mask = compute_mask(conf, T30 + 100.0, CFG, edits)  # times are relative to the first frame
    lower = [joint_names().index(n) for n in body_parts()["lower"]]
    upper = [joint_names().index(n) for n in body_parts()["upper"]]
    rows = (T30 >= 0.5 - 1e-9) & (T30 <= 1.0 + 1e-9)
    assert not mask[np.ix_(rows, lower)].any()
    assert mask[np.ix_(~rows, lower)].all()
    assert mask[:, upper].all()  # the forced arm includes the never-confident wrist


def test_body_parts_follow_conventions() -> None:
    parts = body_parts()
    assert parts["lower"] == ("Pelvis", "L_Hip", "L_Knee", "L_Ankle", "L_Toe", "R_Hip", "R_Knee", "R_Ankle", "R_Toe")
    assert len(parts["upper"]) == 15 and "Head" in parts["upper"]
    assert parts["left_arm"] == ("L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Hand")
    assert set(parts["lower"]) | set(parts["upper"]) == set(joint_names())


def test_bad_edit_names_the_source() -> None:
    with pytest.raises(InputError, match="edits.yaml: edit part 'legs'"):
        parse_edit({"part": "legs", "action": "drop"}, "edits.yaml")
    with pytest.raises(InputError, match="action 'hide'"):
        parse_edit({"part": "lower", "action": "hide"}, "x")


def _write_reference(run_dir: Path, ped: str, conf: np.ndarray) -> None:
    T = len(conf)
    quat = np.zeros((T, 24, 4))
    quat[..., 0] = 1.0
    write_npz(run_dir / "seg" / "pose3d" / ped / "reference.npz", meta={"fps": 30.0, "t0": 2.0},
              root_pos=np.zeros((T, 3)), local_quat=quat, conf=conf)


def test_stage_writes_mask_and_png_deterministically(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    conf = rng.uniform(0.2, 1.0, size=(45, 24))
    _write_reference(tmp_path, "p1", conf)
    cfg = load_config(overrides={"masks": {"edits": [{"part": "right_arm", "action": "drop", "start": 0.0, "end": 0.5}]}})
    ctx = StageContext("masks", cfg, tmp_path, tmp_path, "seg", "p1")
    run_stage(ctx)
    out = tmp_path / "seg" / "masks" / "p1"
    arrays, meta = read_npz(out / "mask.npz")
    assert arrays["mask"].shape == (45, 24) and arrays["mask"].dtype == bool
    np.testing.assert_allclose(arrays["t"], 2.0 + np.arange(45) / 30)
    assert meta["n_edits"] == 1 and meta["config_hash"]
    assert not arrays["mask"][:16, joint_names().index("R_Elbow")].any()
    png = (out / "mask.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    import imageio.v3 as iio

    img = iio.imread(png)  # decodes: two 10 x 7 in heat maps, not a blank canvas
    assert img.ndim == 3 and img.shape[0] > 300 and img.shape[1] > 500
    assert img[..., :3].std() > 20 and len(np.unique(img[..., :3].reshape(-1, 3), axis=0)) > 50
    first = (out / "mask.npz").read_bytes()
    run_stage(ctx)
    assert (out / "mask.npz").read_bytes() == first
    assert (out / "mask.png").read_bytes() == png


def test_stage_rejects_bad_conf_shape(tmp_path: Path) -> None:
    _write_reference(tmp_path, "p2", np.ones((10, 24)))
    path = tmp_path / "seg" / "pose3d" / "p2" / "reference.npz"
    write_npz(path, meta={"fps": 30.0, "t0": 0.0}, conf=np.ones((10, 23)))
    ctx = StageContext("masks", load_config(), tmp_path, tmp_path, "seg", "p2")
    with pytest.raises(InputError, match=r"reference\.npz: 'conf' has shape \(10, 23\)"):
        run_stage(ctx)
