"""The masks stage's rules exactly at their boundaries, overlapping edits, edits_file, and properties
(hypothesis) that hold for any confidences."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from pacerplus.core.artefacts import read_npz, write_npz
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.masks.settings import MaskEdit, MasksSettings
from pacerplus.stages.masks.stage import body_parts, compute_mask, joint_names, load_edits_file, runs

ON, OFF = 0.5, 0.3
T30 = np.arange(60) / 30.0
J = 5  # the joint under test (L_Ankle is 7; any joint works)


def _one_joint(values: list[float], cfg: MasksSettings) -> list[int]:
    conf = np.full((len(values), 24), 0.9)
    conf[:, J] = values
    return compute_mask(conf, T30[: len(values)], cfg)[:, J].astype(int).tolist()


def test_confidence_exactly_at_threshold_on_enters_and_at_threshold_off_stays() -> None:
    cfg = MasksSettings(ON, OFF, 1.0, 1, 0)
    below_on = np.nextafter(ON, 0.0)
    below_off = np.nextafter(OFF, 0.0)
    assert _one_joint([below_on, ON, OFF, OFF, below_off, OFF, ON], cfg) == [0, 1, 1, 1, 0, 0, 1]
    # a joint whose best confidence is exactly threshold_on has been seen; just below it, never
    assert _one_joint([0.0, ON, 0.0], cfg) == [0, 1, 0]
    assert _one_joint([0.0, below_on, 0.0], cfg) == [0, 0, 0]


def test_runs_of_exactly_min_run_frames_are_kept_one_shorter_dropped() -> None:
    cfg = MasksSettings(ON, OFF, 1.0, 4, 0)
    values = [0.0] * 2 + [0.9] * 4 + [0.0] * 2 + [0.9] * 3 + [0.0] * 2
    assert _one_joint(values, cfg) == [0, 0, 1, 1, 1, 1, 0, 0, 0, 0, 0, 0, 0]
    # runs at the clip's ends count the same
    assert _one_joint([0.9] * 4 + [0.0] * 3 + [0.9] * 3, cfg) == [1] * 4 + [0] * 6


def test_gaps_shorter_than_fill_gap_frames_are_filled_exactly_that_long_are_not() -> None:
    cfg = MasksSettings(ON, OFF, 1.0, 1, 3)
    values = [0.9] * 2 + [0.0] * 2 + [0.9] * 2 + [0.0] * 3 + [0.9] * 2
    assert _one_joint(values, cfg) == [1] * 6 + [0] * 3 + [1] * 2
    # a gap at the start or end is not between two runs: never filled
    assert _one_joint([0.0] + [0.9] * 3 + [0.0], cfg) == [0, 1, 1, 1, 0]


def test_gap_filling_comes_before_the_run_length_rule() -> None:
    """Two 2-frame runs with a 1-frame gap, min_run 5, fill_gap 2: filled first, the 5-frame run is kept."""
    assert _one_joint([0.9, 0.9, 0.0, 0.9, 0.9], MasksSettings(ON, OFF, 1.0, 5, 2)) == [1] * 5
    assert _one_joint([0.9, 0.9, 0.0, 0.9, 0.9], MasksSettings(ON, OFF, 1.0, 5, 1)) == [0] * 5


def test_whole_body_fraction_exactly_reached_trusts_the_whole_frame() -> None:
    conf = np.full((10, 24), 0.9)
    conf[:, 3] = 0.0  # one joint of 24 never confident ...
    conf[:5, 4] = 0.0  # ... and a second one on frames 0-4
    mask = compute_mask(conf, T30[:10], MasksSettings(ON, OFF, 23 / 24, 1, 0))
    assert not mask[:, 3].any()  # never seen: 0 even on whole-body frames
    assert not mask[:5, 4].any()  # 22 of 24 on frames 0-4: below the fraction
    assert mask[5:].sum() == 5 * 23  # 23 of 24 on frames 5-9: exactly the fraction, every seen joint trusted


def test_overlapping_edits_later_wins() -> None:
    conf = np.full((60, 24), 0.9)
    knee = joint_names().index("L_Knee")
    lower = [joint_names().index(n) for n in body_parts()["lower"]]
    cfg = MasksSettings(ON, OFF, 1.0, 1, 0)
    drop_then_force = (MaskEdit("lower", "drop", 0.0, 1.0), MaskEdit("L_Knee", "force", 0.5, 1.5))
    mask = compute_mask(conf, T30, cfg, drop_then_force)
    t = T30
    assert mask[(t >= 0.5 - 1e-9) & (t <= 1.0 + 1e-9), knee].all()  # the later force wins on the overlap
    assert not mask[t < 0.5 - 1e-9][:, lower].any()
    others = [j for j in lower if j != knee]
    assert not mask[(t >= 0.5 - 1e-9) & (t <= 1.0 + 1e-9)][:, others].any()
    force_then_drop = (MaskEdit("L_Knee", "force", 0.5, 1.5), MaskEdit("lower", "drop", 0.0, 1.0))
    mask2 = compute_mask(conf, T30, cfg, force_then_drop)
    assert not mask2[t <= 1.0 + 1e-9, knee].any() and mask2[t > 1.0 + 1e-9, knee].all()


def test_edit_windows_include_both_end_frames() -> None:
    """start and end are inclusive: a window from frame 15's time to frame 30's covers 16 frames."""
    conf = np.full((60, 24), 0.9)
    mask = compute_mask(conf, T30 + 7.0, MasksSettings(ON, OFF, 1.0, 1, 0), (MaskEdit("whole", "drop", 15 / 30, 30 / 30),))
    dropped = ~mask.any(axis=1)
    assert np.flatnonzero(dropped).tolist() == list(range(15, 31))


def _write_reference(run_dir: Path, conf: np.ndarray) -> None:
    T = len(conf)
    quat = np.zeros((T, 24, 4))
    quat[..., 0] = 1.0
    write_npz(run_dir / "seg" / "pose3d" / "p" / "reference.npz", meta={"fps": 30.0, "t0": 3.0},
              root_pos=np.zeros((T, 3)), local_quat=quat, conf=conf)


def test_edits_file_is_read_after_the_config_edits(tmp_path: Path) -> None:
    _write_reference(tmp_path, np.full((30, 24), 0.9))
    edits = tmp_path / "edits.yaml"
    edits.write_text(yaml.safe_dump({"edits": [{"part": "left_arm", "action": "force", "start": 0.5, "end": None}]}))
    cfg = load_config(overrides={"masks": {"edits": [{"part": "upper", "action": "drop", "start": 0.0, "end": 0.8}],
                                           "edits_file": str(edits)}})
    run_stage(StageContext("masks", cfg, tmp_path, tmp_path, "seg", "p"))
    arrays, meta = read_npz(tmp_path / "seg" / "masks" / "p" / "mask.npz")
    mask = arrays["mask"]
    assert meta["n_edits"] == 2
    arm = [joint_names().index(n) for n in body_parts()["left_arm"]]
    rest = [joint_names().index(n) for n in body_parts()["upper"] if n not in body_parts()["left_arm"]]
    assert not mask[:15, arm].any() and mask[15:, arm].all()  # the file's force (from 0.5 s) wins over the config's drop
    assert not mask[:25, rest].any() and mask[25:, rest].all()  # dropped to 0.8 s inclusive (frame 24)


def test_edits_file_as_a_plain_list_and_a_missing_one(tmp_path: Path) -> None:
    path = tmp_path / "list.yaml"
    path.write_text(yaml.safe_dump([{"part": "R_Knee", "action": "drop"}]))
    assert load_edits_file(path) == (MaskEdit("R_Knee", "drop", None, None),)
    with pytest.raises(InputError, match="missing.yaml: mask edit file not found"):
        load_edits_file(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("edits: 3\n")
    with pytest.raises(InputError, match="expected a list of edits"):
        load_edits_file(bad)


# -- properties, for any confidences ---------------------------------------------------------------

CONF = arrays(np.float64, st.tuples(st.integers(1, 40), st.just(24)), elements=st.floats(0.0, 1.0, width=32))
CFGS = st.builds(lambda on, gap, fill, run, whole: MasksSettings(on, on - gap, whole, run, fill),
                 st.floats(0.2, 0.9), st.floats(0.0, 0.2), st.integers(0, 4), st.integers(1, 6), st.sampled_from([1.0, 0.75]))


@settings(max_examples=20, deadline=None, database=None)
@given(CONF, CFGS)
def test_trusted_runs_are_never_shorter_than_min_run_frames(conf: np.ndarray, cfg: MasksSettings) -> None:
    mask = compute_mask(conf, T30[: len(conf)] if len(conf) <= 60 else np.arange(len(conf)) / 30, cfg)
    assert mask.shape == conf.shape and mask.dtype == bool
    for j in range(24):
        assert all(b - a >= cfg.min_run_frames for a, b, v in runs(mask[:, j]) if v)
        if not (conf[:, j] >= cfg.threshold_on).any():
            assert not mask[:, j].any()  # never seen: never trusted


@settings(max_examples=20, deadline=None, database=None)
@given(CONF, CFGS, st.floats(0.0, 0.3))
def test_more_confidence_never_untrusts_a_joint_frame(conf: np.ndarray, cfg: MasksSettings, boost: float) -> None:
    t = np.arange(len(conf)) / 30
    before = compute_mask(conf, t, cfg)
    after = compute_mask(np.minimum(conf + boost, 1.0), t, cfg)
    assert not (before & ~after).any()


@settings(max_examples=20, deadline=None, database=None)
@given(CONF, CFGS)
def test_a_whole_body_force_over_the_clip_trusts_everything_and_a_drop_nothing(conf: np.ndarray, cfg: MasksSettings) -> None:
    t = 5.0 + np.arange(len(conf)) / 30
    assert compute_mask(conf, t, cfg, (MaskEdit("whole", "force"),)).all()
    assert not compute_mask(conf, t, cfg, (MaskEdit("whole", "drop"),)).any()
