"""Behaviour cloning and ONNX export (issue 24): the smoke config end to end, collect -> fit -> export.

The shards come from `pacerplus train collect --config pacerplus/configs/train/smoke.yaml` (two 1 s items);
the fit is the smoke config's tiny MLP. What is checked: the observation cache is keyed by the
shard's bytes, items are held out whole and deterministically, a fit is deterministic and a killed
fit resumes to the same weights, the curves and summary are written, the ONNX file gives torch's
outputs and refuses another layout, and bad input is one line.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from pacerplus.pipeline.cli import main
from pacerplus.core.errors import InputError
from pacerplus.core.paths import CONFIG_DIR
from pacerplus.policy.collect import load_train_config
from pacerplus.policy.export import compare, load_model
from pacerplus.policy.fit import fit
from pacerplus.policy.fitdata import cached_rows, held_out, shard_files
from pacerplus.stages.simulate.policy.observations import OBS_DIM
from pacerplus.stages.simulate.policy.runtime import OnnxPolicy

SMOKE = CONFIG_DIR / "train" / "smoke.yaml"


@pytest.fixture(scope="module")
def smoke(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """Smoke shards, a fit of them and its ONNX export (through the CLI, as CI runs it)."""
    root = tmp_path_factory.mktemp("bc")
    assert main(["train", "collect", "--config", str(SMOKE), "--out", str(root / "data")]) == 0
    assert main(["train", "fit", "--config", str(SMOKE), "--data", str(root / "data"), "--out", str(root / "model")]) == 0
    assert main(["train", "export", "--model", str(root / "model"), "--out", str(root / "policy.onnx")]) == 0
    return {"root": root, "data": root / "data", "model": root / "model", "onnx": root / "policy.onnx"}


def _fit_cfg(**over) -> dict:
    return {**load_train_config(SMOKE)["fit"], **over}


def test_fit_writes_curves_summary_and_split(smoke: dict[str, Path]) -> None:
    model = smoke["model"]
    rows = list(csv.DictReader(open(model / "curves.csv")))
    epochs = load_train_config(SMOKE)["fit"]["epochs"]
    assert [int(r["epoch"]) for r in rows] == list(range(1, epochs + 1))
    loss = [float(r["train_loss"]) for r in rows]
    assert all(np.isfinite(float(r["val_loss"])) for r in rows)
    assert loss[-1] < loss[0]  # the fit learns something on its own rows
    assert (model / "curves.png").read_bytes()[:4] == b"\x89PNG"
    summary = json.loads((model / "summary.json").read_text())
    split = json.loads((model / "split.json").read_text())
    assert summary["shards"] == 2 and len(split["held_out_items"]) == 1 and len(split["train_items"]) == 1
    assert not set(split["held_out_items"]) & set(split["train_items"])
    assert summary["rows"]["train"] == summary["train_rows_clean"] + summary["train_rows_branch"] > 0
    assert summary["train_rows_branch"] > 0  # branch rows are learned from too


def test_held_out_items_are_deterministic_and_never_all() -> None:
    ids = [f"s0-{i:06d}" for i in range(40)]
    a = held_out(ids, 0.2, 0)
    assert a == held_out(list(reversed(ids)), 0.2, 0) and 2 <= len(a) <= 16
    assert held_out(ids, 0.2, 1) != a
    assert len(held_out(ids[:2], 0.9, 0)) == 1 and held_out(ids[:1], 0.5, 0) == [] and held_out(ids, 0.0, 0) == []


def test_rows_are_cached_by_shard_bytes(smoke: dict[str, Path], tmp_path: Path) -> None:
    shard = shard_files(smoke["data"])[0]
    rows, hit = cached_rows(shard, smoke["root"] / "obs_cache")
    assert hit and rows.obs.shape[1] == OBS_DIM  # the CLI's fit filled the cache beside the model dir
    copy = tmp_path / "shards" / shard.name
    copy.parent.mkdir()
    copy.write_bytes(shard.read_bytes())
    again, hit = cached_rows(copy, smoke["root"] / "obs_cache")
    assert hit and np.array_equal(again.obs, rows.obs)  # same bytes, same key
    with open(copy, "ab") as f:
        f.write(b"\0")  # other bytes: another key (the zip still reads)
    assert not cached_rows(copy, smoke["root"] / "obs_cache")[1]


def test_fit_is_deterministic_and_a_killed_fit_resumes_to_the_same_weights(smoke: dict[str, Path], tmp_path: Path) -> None:
    cfg = _fit_cfg(epochs=4)
    cache = smoke["root"] / "obs_cache"
    whole = fit(cfg, smoke["data"], tmp_path / "whole", cache)
    assert whole.summary["cached_shards"] == 2

    def kill(row: dict) -> None:
        if row["epoch"] == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        fit(cfg, smoke["data"], tmp_path / "killed", cache, on_epoch=kill)
    assert not (tmp_path / "killed" / "model.pt").exists()
    resumed = fit(cfg, smoke["data"], tmp_path / "killed", cache)
    assert resumed.epochs_run == 2 and [r["train_loss"] for r in resumed.curves] == [r["train_loss"] for r in whole.curves]
    a, b = (torch.load(p / "model.pt", weights_only=False)["state_dict"] for p in (tmp_path / "whole", tmp_path / "killed"))
    assert all(torch.equal(a[k], b[k]) for k in a)
    with pytest.raises(InputError, match="another config or dataset"):
        fit(_fit_cfg(epochs=4, lr=3e-3), smoke["data"], tmp_path / "whole", cache)


def test_onnx_gives_torchs_outputs(smoke: dict[str, Path]) -> None:
    net, meta = load_model(smoke["model"])
    policy = OnnxPolicy(smoke["onnx"])
    assert compare(net, policy, n=512, seed=3) <= 1e-5
    x = np.random.default_rng(0).standard_normal((7, OBS_DIM)).astype(np.float32)  # raw, unnormalised observations
    with torch.no_grad():
        assert np.abs(policy(x) - net(torch.from_numpy(x)).numpy()).max() <= 1e-5
    assert policy(x).shape == (7, meta["act_dim"]) and policy.meta["normalizer"] == "folded"


def test_onnx_of_another_layout_or_missing_is_refused(smoke: dict[str, Path], tmp_path: Path) -> None:
    import onnx

    model = onnx.load(str(smoke["onnx"]))
    for p in model.metadata_props:
        if p.key == "layout":
            p.value = json.dumps([["root_height", 1]])
    other = tmp_path / "other.onnx"
    onnx.save(model, str(other))
    with pytest.raises(InputError, match="another observation layout"):
        OnnxPolicy(other)
    with pytest.raises(InputError, match="policy model not found"):
        OnnxPolicy(tmp_path / "none.onnx")


def test_bad_input_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["train", "fit", "--config", str(SMOKE), "--data", str(tmp_path), "--out", str(tmp_path / "m")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no teacher shards" in err[0]
    assert main(["train", "export", "--model", str(tmp_path), "--out", str(tmp_path / "p.onnx")]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no model.pt" in err[0]
