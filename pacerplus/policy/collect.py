"""The teacher-dataset collector behind `pacerplus train collect`.

Per corpus item: the beam search over the whole reference (the clean path), then DART-style
branches off it, each reached state labelled by `Labeller.label`; one shard per item
(`shards.py`). Items whose shard exists are skipped. The output folder remembers the collect
config it was started with (`collect.json`) and refuses a different one (other than `items`).
"""

from __future__ import annotations

import concurrent.futures as cf
import hashlib
import json
import multiprocessing as mp
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.config import deep_merge, load_config, load_yaml_file, validate
from pacerplus.core.errors import ConfigError
from pacerplus.core.paths import TRAIN_CONFIG_DIR
from pacerplus.policy.corpus import CorpusItem, build_reference, corpus_items
from pacerplus.policy.shards import pin_config, read_meta, shard_ids, shard_path, write_shard
from pacerplus.policy.teacher import LabelConfig, Labeller, build_teacher, clean_path, frame_settings, run_branches

TRAIN_DEFAULT = TRAIN_CONFIG_DIR / "default.yaml"
TRAIN_SCHEMA = "train.schema.json"


def load_train_config(path: str | Path | None = None) -> dict[str, Any]:
    """The shipped configs/train/default.yaml with the user's file merged over it, validated."""
    config = _read_mapping(TRAIN_DEFAULT)
    validate(config, TRAIN_SCHEMA, str(TRAIN_DEFAULT))
    if path is not None:
        config = deep_merge(config, _read_mapping(Path(path)))
        validate(config, TRAIN_SCHEMA, str(path))
    return config


def _read_mapping(path: Path) -> dict[str, Any]:
    data = load_yaml_file(path, "training config") or {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def teacher_section(collect_cfg: dict[str, Any]) -> dict[str, Any]:
    """The product's `simulate` section with the collect config's overrides merged in (validated)."""
    return load_config(None, overrides={"simulate": collect_cfg.get("simulate") or {}})["simulate"]


def fingerprint(collect_cfg: dict[str, Any]) -> str:
    """Hash of everything that shapes the shards (the collect config without `items`)."""
    body = {k: v for k, v in collect_cfg.items() if k != "items"}
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


@dataclass
class ItemCost:
    item_id: str
    sim_s: float  # simulated seconds of the clean path
    clean_cpu_s: float
    branch_cpu_s: float
    clean_rows: int
    branch_rows: int
    labels: int
    falls: int


def collect_item(item: CorpusItem, collect_cfg: dict[str, Any], section: dict[str, Any]) -> tuple[dict[str, np.ndarray], dict[str, Any], ItemCost]:
    """Arrays, metadata and cost of one item's shard."""
    ref = build_reference(item)
    teacher = build_teacher(ref, section)
    T, k0 = teacher.target.num_frames, teacher.start_frame
    t0 = time.process_time()
    res = clean_path(teacher, item.seed)
    t1 = time.process_time()
    which = frame_settings(res, T)
    states, ctrl = res.states[k0:], res.ctrl[k0:T - 1]
    frames = np.arange(k0, T - 1)
    fall = res.fall[k0:T - 1]
    usable = ~fall & ~res.fall[k0 + 1:T]  # branches leave from any searched row, in the main setting's physics
    br_cfg, lab_cfg = collect_cfg["branches"], collect_cfg["label"]
    labeller = Labeller(teacher, LabelConfig(int(lab_cfg["window"]), int(lab_cfg["beam"]), int(lab_cfg["samples"]),
                                             lab_cfg.get("lookahead_steps")), item.seed)
    try:
        br = run_branches(labeller, states[:-1], ctrl, frames, usable, which[k0:T - 1] == 0, int(br_cfg["every"]), int(br_cfg["length"]),
                          float(br_cfg["sigma"]), float(br_cfg["ankle_scale"]), item.seed)
    finally:
        labeller.close()
    t2 = time.process_time()
    sim_s = max((T - 1 - k0) / teacher.target.fps, 1e-9)
    cost = ItemCost(item.item_id, sim_s, t1 - t0, t2 - t1, len(frames), len(br.frame), br.labels, len(res.falls))
    arrays = {
        "ref_root_pos": ref.clip.root_pos, "ref_local_quat": ref.clip.local_quat, "ref_mask": ref.mask,
        "clean_state": states, "clean_ctrl": ctrl, "clean_setting": which[k0:T - 1], "clean_fall": fall,
        "branch_state": br.state, "branch_label": br.label, "branch_exec": br.exec_ctrl, "branch_executed": br.executed,
        "branch_label_ok": br.label_ok, "branch_frame": br.frame, "branch_id": br.branch, "branch_step": br.step,
    }
    sim = teacher.main.sim
    meta = {
        "item": item.to_dict(), "num_frames": int(T), "start_frame": int(k0), "fps": float(teacher.target.fps),
        "nstate": int(sim.nstate), "nu": int(sim.model.nu), "physics_timestep": sim.timestep,
        "state_spec": "mjSTATE_FULLPHYSICS", "collect": {k: v for k, v in collect_cfg.items() if k != "items"},
        "fingerprint": fingerprint(collect_cfg), "teacher_section": section, "falls": res.falls, "windows": res.windows,
        "cost": {"sim_s": sim_s, "clean_cpu_s": cost.clean_cpu_s, "branch_cpu_s": cost.branch_cpu_s,
                 "labels": br.labels, "clean_rows": cost.clean_rows, "branch_rows": cost.branch_rows},
    }
    return arrays, meta, cost


def _work(item_dict: dict[str, Any], collect_cfg: dict[str, Any], section: dict[str, Any], out: str) -> ItemCost | str:
    """Collect and write one item's shard; its cost, or a one-line error (the item is retried by the next run)."""
    item = CorpusItem.from_dict(item_dict)
    try:
        arrays, meta, cost = collect_item(item, collect_cfg, section)
    except Exception as exc:  # noqa: BLE001 - one bad item must not stop a long collection
        return f"{item.item_id}: {type(exc).__name__}: {exc}".splitlines()[0]
    write_shard(shard_path(Path(out), item.item_id), arrays, meta)
    return cost


@dataclass
class Summary:
    todo: int
    skipped: int
    costs: list[ItemCost]
    failed: list[str] = field(default_factory=list)  # one-line errors of items that raised (no shard written)

    def totals(self) -> dict[str, float]:
        sim = sum(c.sim_s for c in self.costs)
        return {"sim_s": sim, "clean_cpu_s": sum(c.clean_cpu_s for c in self.costs),
                "branch_cpu_s": sum(c.branch_cpu_s for c in self.costs), "labels": sum(c.labels for c in self.costs),
                "clean_rows": sum(c.clean_rows for c in self.costs), "branch_rows": sum(c.branch_rows for c in self.costs),
                "falls": sum(c.falls for c in self.costs)}


def check_out_dir(out: Path, collect_cfg: dict[str, Any]) -> None:
    """Record the config in out/collect.json, or refuse a folder collected with another one."""
    pin_config(out / "collect.json", fingerprint(collect_cfg), {"collect": {k: v for k, v in collect_cfg.items() if k != "items"}},
               "collected with another collect config")


def collect(collect_cfg: dict[str, Any], out: Path, items: int | None = None, workers: int = 1,
            on_start: Callable[[list[CorpusItem]], None] | None = None,
            on_done: Callable[[CorpusItem, ItemCost | str], None] | None = None) -> Summary:
    """Collect shards for items 0..items-1 (default: the config's count) into `out`, skipping finished ones."""
    out = Path(out)
    count = int(collect_cfg["items"] if items is None else items)
    check_out_dir(out, collect_cfg)
    section = teacher_section(collect_cfg)
    for stale in (out / "shards").glob(".*.tmp"):  # a shard being written when a run was killed
        stale.unlink(missing_ok=True)
    done = shard_ids(out)
    all_items = corpus_items(collect_cfg["corpus"], int(collect_cfg["seed"]), count)
    todo = [it for it in all_items if it.item_id not in done]
    if on_start:
        on_start(todo)
    summary = Summary(len(todo), len(all_items) - len(todo), [])

    def done_one(it: CorpusItem, result: ItemCost | str) -> None:
        (summary.failed if isinstance(result, str) else summary.costs).append(result)
        if on_done:
            on_done(it, result)

    if workers <= 1:
        for it in todo:
            done_one(it, _work(it.to_dict(), collect_cfg, section, str(out)))
    else:
        with cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(_work, it.to_dict(), collect_cfg, section, str(out)): it for it in todo}
            for fut in cf.as_completed(futures):
                done_one(futures[fut], fut.result())
    return summary


def dataset_totals(out: Path) -> dict[str, float]:
    """Shards, simulated seconds, clean and branch rows of everything under `out`."""
    ids = sorted(shard_ids(out))
    tot = {"shards": len(ids), "sim_s": 0.0, "clean_rows": 0, "branch_rows": 0, "clean_cpu_s": 0.0, "branch_cpu_s": 0.0}
    for i in ids:
        meta = read_meta(shard_path(out, i))
        c = meta.get("cost", {})
        for k in ("sim_s", "clean_rows", "branch_rows", "clean_cpu_s", "branch_cpu_s"):
            tot[k] += c.get(k, 0)
    return tot
