"""`pacerplus train collect` on the smoke config: shards that resume, and data that replays physically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pacerplus.pipeline.cli import main
from pacerplus.core.paths import CONFIG_DIR
from pacerplus.policy.collect import load_train_config, teacher_section
from pacerplus.policy.corpus import CorpusItem, build_reference, reference_from_arrays
from pacerplus.policy.shards import read_shard, shard_ids
from pacerplus.policy.teacher import LabelConfig, Labeller, build_teacher

SMOKE = CONFIG_DIR / "train" / "smoke.yaml"


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("teacher")
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(out)]) == 0
    return out


def _mtimes(out: Path) -> dict[str, int]:
    return {p.name: p.stat().st_mtime_ns for p in (out / "shards").glob("*.npz")}


def test_collect_resumes_and_redoes_only_missing_shards(dataset: Path, capsys) -> None:
    assert shard_ids(dataset) == {"s0-000000", "s0-000001"}
    before = _mtimes(dataset)
    capsys.readouterr()
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(dataset)]) == 0
    assert "0 item(s) written, 2 already there" in capsys.readouterr().out
    assert _mtimes(dataset) == before
    (dataset / "shards" / "s0-000001.npz").unlink()
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(dataset)]) == 0
    out = capsys.readouterr().out
    assert "1 item(s) written, 1 already there" in out and "CPU s per simulated s" in out
    after = _mtimes(dataset)
    assert after["s0-000000.npz"] == before["s0-000000.npz"] and set(after) == set(before)
    a1, _ = read_shard(dataset / "shards" / "s0-000001.npz")
    assert a1["clean_state"].shape[0] == a1["clean_ctrl"].shape[0] + 1


def test_shards_replay_to_their_next_states_with_their_ctrl(dataset: Path) -> None:
    section = teacher_section(load_train_config(SMOKE)["collect"])
    for path in sorted((dataset / "shards").glob("*.npz")):
        a, meta = read_shard(path)
        item = CorpusItem.from_dict(meta["item"])
        ref = reference_from_arrays(a["ref_root_pos"], a["ref_local_quat"], a["ref_mask"], meta["item"]["terrain"])
        rebuilt = build_reference(item)  # the item spec alone rebuilds the stored reference
        np.testing.assert_array_equal(rebuilt.clip.root_pos, a["ref_root_pos"])
        np.testing.assert_array_equal(rebuilt.mask, a["ref_mask"])
        teacher = build_teacher(ref, section)
        lab = Labeller(teacher, LabelConfig(), 0)
        k0 = meta["start_frame"]
        states, ctrl = a["clean_state"], a["clean_ctrl"]
        assert states.shape[1] == meta["nstate"] and len(ctrl) == meta["num_frames"] - 1 - k0
        assert meta["teacher_section"] == section
        rows = [i for i in range(len(ctrl)) if a["clean_setting"][i] == 0 and not a["clean_fall"][i]]
        assert len(rows) > 0.9 * len(ctrl)
        for i in rows:
            np.testing.assert_array_equal(lab.step(states[i], ctrl[i], k0 + i), states[i + 1])
        bs, ex = a["branch_state"], a["branch_exec"]
        executed = np.flatnonzero(a["branch_executed"])
        assert len(executed) > 0 and (a["branch_step"][executed + 1] == a["branch_step"][executed] + 1).all()
        for i in executed:
            np.testing.assert_array_equal(lab.step(bs[i], ex[i], int(a["branch_frame"][i])), bs[i + 1])
        starts = np.flatnonzero(a["branch_step"] == 0)
        assert len(starts) > 0
        for i in starts:  # a branch starts on the clean path, labelled with the clean ctrl where the main setting ran
            r = int(a["branch_frame"][i]) - k0
            np.testing.assert_array_equal(bs[i], states[r])
            assert a["clean_setting"][r] == 0
            np.testing.assert_array_equal(a["branch_label"][i], ctrl[r])
        noise = ex[executed] - a["branch_label"][executed]
        assert 0.01 < noise.std() < 0.1  # sigma 0.05 on the hinges (ankles narrower, some clipped)
        lab.close()


def test_label_is_deterministic_and_tracks_the_path(dataset: Path) -> None:
    a, meta = read_shard(sorted((dataset / "shards").glob("*.npz"))[0])
    ref = reference_from_arrays(a["ref_root_pos"], a["ref_local_quat"], a["ref_mask"], meta["item"]["terrain"])
    teacher = build_teacher(ref, teacher_section(load_train_config(SMOKE)["collect"]))
    lab = Labeller(teacher, LabelConfig(window=3, beam=2, samples=8, lookahead_steps=3), seed=5)
    k = meta["start_frame"] + 4
    x = a["clean_state"][4]
    one, two = lab.label(x, k), lab.label(x, k)
    np.testing.assert_array_equal(one.ctrl, two.ctrl)
    assert one.ok and one.frames == 3
    others = [lab.label(x, k, key=key).ctrl for key in range(1, 5)]
    assert any(not np.array_equal(o, one.ctrl) for o in others)  # other keys sample anew
    assert np.abs(one.ctrl - a["clean_ctrl"][4]).max() < 0.5  # near the teacher's own choice there
    with pytest.raises(ValueError):
        lab.label(x, meta["num_frames"] - 1)
    lab.close()


def test_bad_config_is_one_line_error(tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("collect:\n  branches: {every: -1}\n")
    assert main(["train", "collect", "--config", str(bad), "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "collect.branches.every" in err[0]
    other = tmp_path / "other.yaml"
    other.write_text(SMOKE.read_text().replace("every: 10", "every: 5"))
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(tmp_path / "d"), "--items", "0"]) == 0
    assert main(["train", "collect", "--config", str(other), "--out", str(tmp_path / "d"), "--items", "0"]) == 3
    assert "another collect config" in capsys.readouterr().err


def test_branches_from_rows_another_setting_searched_are_labelled_by_the_labeller(dataset: Path) -> None:
    from pacerplus.policy.teacher import run_branches

    a, meta = read_shard(dataset / "shards" / "s0-000000.npz")
    ref = reference_from_arrays(a["ref_root_pos"], a["ref_local_quat"], a["ref_mask"], meta["item"]["terrain"])
    teacher = build_teacher(ref, teacher_section(load_train_config(SMOKE)["collect"]))
    cfg = LabelConfig(window=3, beam=2, samples=4, lookahead_steps=3)
    lab = Labeller(teacher, cfg, seed=3)
    F = len(a["clean_ctrl"])
    frames = meta["start_frame"] + np.arange(F)
    br = run_branches(lab, a["clean_state"][:-1], a["clean_ctrl"], frames, np.ones(F, bool), np.zeros(F, bool),
                      every=10, length=1, sigma=0.05, ankle_scale=0.3, seed=3)
    starts = np.flatnonzero(br.step == 0)
    assert len(starts) >= 2 and br.labels == 2 * len(starts)  # row 0 and row 1 of each branch labelled
    fresh = Labeller(teacher, cfg, seed=3)
    for b, i in enumerate(starts):
        np.testing.assert_array_equal(br.label[i], fresh.label(br.state[i], int(br.frame[i]), key=1000 * b + 999).ctrl)
    lab.close()
    fresh.close()


def test_shard_rows_give_observations_and_actions_that_reproduce_the_labels(dataset: Path) -> None:
    from pacerplus.stages.simulate.policy.actions import action_lead, ctrl_from_action, nominal_ctrl
    from pacerplus.policy.dataset import shard_rows
    from pacerplus.stages.simulate.policy.observations import OBS_DIM, SLICES

    section = teacher_section(load_train_config(SMOKE)["collect"])
    path = dataset / "shards" / "s0-000000.npz"
    rows = shard_rows(path, section)
    a, meta = read_shard(path)
    n_clean = int((~a["clean_fall"]).sum())
    assert rows.obs.shape == (n_clean + len(a["branch_label"]), OBS_DIM) and np.isfinite(rows.obs).all()
    assert rows.branch.sum() == len(a["branch_label"]) and not rows.branch[:n_clean].any()
    ref = reference_from_arrays(a["ref_root_pos"], a["ref_local_quat"], a["ref_mask"], meta["item"]["terrain"])
    teacher = build_teacher(ref, section)
    nominal = nominal_ctrl(teacher.target, rows.frame, action_lead(teacher.main.sim, section))
    ctrl = ctrl_from_action(rows.action.astype(float), nominal, teacher.main.sim)
    np.testing.assert_allclose(ctrl[:n_clean], a["clean_ctrl"][~a["clean_fall"]], atol=1e-5)  # float32 actions
    np.testing.assert_allclose(rows.obs[:, SLICES["root_height"]].ravel(), a["clean_state"][:n_clean, 3][~a["clean_fall"]].tolist()
                               + a["branch_state"][:, 3].tolist(), atol=1e-5)  # flat ground: height = qpos z


def test_an_item_that_raises_is_reported_and_retried_next_run(tmp_path: Path, capsys, monkeypatch) -> None:
    import pacerplus.policy.collect as collect_mod

    real = collect_mod.collect_item

    def flaky(item, cfg, section):
        if item.item_id == "s0-000000":
            raise FloatingPointError("injected for the test\nsecond line")
        return real(item, cfg, section)

    out = tmp_path / "d"
    monkeypatch.setattr(collect_mod, "collect_item", flaky)
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(out)]) == 1
    text = capsys.readouterr()
    assert "1 failed (retried by the next run): s0-000000: FloatingPointError: injected for the test" in text.out
    assert "second line" not in text.out + text.err
    assert shard_ids(out) == {"s0-000001"}
    monkeypatch.setattr(collect_mod, "collect_item", real)
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(out)]) == 0
    assert shard_ids(out) == {"s0-000000", "s0-000001"}
