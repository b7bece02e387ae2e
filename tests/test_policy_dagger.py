"""`pacerplus train dagger` (issue 24) on the smoke config: round 0 on noisy reference states, round 1 on the states
the round-0 student visits, each round a refit on every round's shards and an ONNX export.

Checked: two rounds run through the CLI and write their pieces; a rerun does nothing; a round killed after its shards
resumes at the missing fit / export / evaluation and gives the same figures; another config is refused; the CSV has
one row per round; the shards are teacher shards that `train fit` reads (a DAgger folder as --data); the last model
loads and `simulate.controller: policy` runs with it.
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.errors import ConfigError
from pacerplus.core.paths import CONFIG_DIR
from pacerplus.pipeline.cli import main
from pacerplus.policy.collect import load_train_config
from pacerplus.policy.dagger import CSV_FIELDS, dagger, round_dir
from pacerplus.policy.dataset import shard_rows
from pacerplus.policy.fitdata import shard_files, teacher_section_of
from pacerplus.stages.simulate.policy.observations import OBS_DIM
from pacerplus.stages.simulate.policy.runtime import OnnxPolicy
from pacerplus.policy.shards import read_shard

SMOKE = CONFIG_DIR / "train" / "smoke.yaml"


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dagger") / "run"
    assert main(["train", "dagger", "--config", str(SMOKE), "--out", str(out)]) == 0
    return out


def _pieces(out: Path) -> dict[str, int]:
    return {str(p.relative_to(out)): p.stat().st_mtime_ns for p in out.rglob("*")
            if p.is_file() and "obs_cache" not in p.parts and p.name not in ("dagger.csv", "dagger.png")}


def test_two_rounds_write_their_pieces(run: Path) -> None:
    cfg = load_train_config(SMOKE)
    items = cfg["dagger"]["items"]
    for r in (0, 1):
        rd = round_dir(run, r)
        assert len(list((rd / "shards").glob("*.npz"))) == items
        assert (rd / "model" / "model.pt").is_file() and (rd / "policy.onnx").is_file()
        ev = json.loads((rd / "eval.json").read_text())
        assert len(ev["train"]["items"]) == items and len(ev["held_out"]["items"]) == cfg["dagger"]["held_out"]
    a0, m0 = read_shard(sorted((round_dir(run, 0) / "shards").glob("*.npz"))[0])
    a1, m1 = read_shard(sorted((round_dir(run, 1) / "shards").glob("*.npz"))[0])
    assert m0["dagger"]["kind"] == "reference" and m1["dagger"]["kind"] == "student"
    assert len(a0["clean_ctrl"]) == 0 and len(a0["branch_label"]) == m0["cost"]["labels"] > 0
    every = cfg["dagger"]["every"]
    assert np.all(np.diff(a0["branch_frame"]) == every) and a0["branch_frame"][0] == m0["start_frame"]
    assert m1["item"] == m0["item"]  # the same training references every round


def test_csv_has_a_row_per_round(run: Path) -> None:
    rows = list(csv.DictReader(open(run / "dagger.csv")))
    assert [int(r["round"]) for r in rows] == [0, 1] and list(rows[0]) == list(CSV_FIELDS)
    assert int(rows[1]["rows"]) > int(rows[0]["rows"]) > 0  # round 1 refits on both rounds' rows
    for r in rows:
        assert np.isfinite(float(r["train_falls_per_s"])) and np.isfinite(float(r["held_out_falls_per_s"]))
        assert float(r["train_track_err_m"]) > 0 and float(r["cpu_s"]) > 0 and float(r["train_sim_s"]) > 0
    assert (run / "dagger.png").read_bytes()[:4] == b"\x89PNG"


def test_rerun_does_nothing_and_a_killed_round_resumes(run: Path) -> None:
    cfg = load_train_config(SMOKE)
    before = _pieces(run)
    rep = dagger(cfg, run)
    assert rep.done == {"shards": 0, "fits": 0, "exports": 0, "evals": 0} and len(rep.rows) == 2
    assert _pieces(run) == before
    ev = json.loads((round_dir(run, 1) / "eval.json").read_text())
    # killed after round 1's shards: its fit, export and evaluation are made again, to the same figures
    shutil.rmtree(round_dir(run, 1) / "model")
    (round_dir(run, 1) / "policy.onnx").unlink()
    (round_dir(run, 1) / "eval.json").unlink()
    rep = dagger(cfg, run)
    assert rep.done == {"shards": 0, "fits": 1, "exports": 1, "evals": 1}
    again = json.loads((round_dir(run, 1) / "eval.json").read_text())
    for part in ("train", "held_out"):
        assert [(i["item"], i["falls"], i["track_err_m"]) for i in again[part]["items"]] == \
               [(i["item"], i["falls"], i["track_err_m"]) for i in ev[part]["items"]]


def test_another_config_is_refused(run: Path) -> None:
    cfg = load_train_config(SMOKE)
    cfg["dagger"]["every"] = 5
    with pytest.raises(ConfigError, match="another config"):
        dagger(cfg, run)


def test_fit_reads_the_dagger_shards(run: Path) -> None:
    files = shard_files(run)  # a DAgger folder as `train fit --data`: every round's shards
    assert len(files) == 4 and {f.parent.parent.name for f in files} == {"round_00", "round_01"}
    a, meta = read_shard(files[-1])
    rows = shard_rows(files[-1], teacher_section_of(meta))
    assert rows.obs.shape == (len(a["branch_label"]), OBS_DIM) and rows.branch.all()


def test_model_loads_and_controller_policy_runs(run: Path, tmp_path: Path) -> None:
    from test_simulate_policy import _run  # the simulate stage with `controller: policy` on a short walk

    model = round_dir(run, 1) / "policy.onnx"
    assert OnnxPolicy(model)(np.zeros((2, OBS_DIM), np.float32)).shape == (2, 69)
    _, arrays, metas = _run(tmp_path, model)
    for v, a in arrays.items():
        assert metas[v]["controller"] == "policy" and np.isfinite(a["qpos"]).all() and metas[v]["external_force"] == 0.0


def test_student_frames_skip_fall_recovery_and_restart_after_a_reset() -> None:
    from pacerplus.policy.dagger import Rollout, student_frames

    fall = np.zeros(20, bool)
    fall[8:11] = True  # a fall at frame 8, recovery, the reset at frame 10 (flagged too)
    ro = Rollout(np.zeros((20, 1)), np.zeros((20, 69)), fall, [{"frame": 8}], 1.0, 0.0, 0.0)
    assert student_frames(ro, 2, 3, False).tolist() == [2, 5, 11, 14, 17]  # frame 19 = T - 1 has nothing left to label
    assert student_frames(ro, 2, 3, True).tolist() == [2, 5]
    assert student_frames(ro, 0, 1, True).tolist() == list(range(8))
