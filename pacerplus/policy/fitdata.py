"""The fit's data: teacher shards -> cached observation / action rows, and the held-out split by item.

Rows of a shard are built once (`dataset.shard_rows`, the costly part: forward kinematics per
state) and cached as `CACHE/<item>-<key>.npz`, the key hashing the shard file's bytes, the
observation layout signature and `ROWS_VERSION`; a refit reads the cache, a changed shard or
layout builds anew. The split holds whole items out (a deterministic hash of seed and id).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import atomic_path
from pacerplus.core.errors import InputError
from pacerplus.policy.dataset import Rows, shard_rows
from pacerplus.stages.simulate.policy.observations import layout_signature
from pacerplus.policy.shards import SUFFIX, read_meta

ROWS_VERSION = 1  # bump when shard_rows changes what it returns for the same shard and layout
FIELDS = ("obs", "action", "branch", "label_ok", "setting", "frame")


def shard_files(data: Path | Sequence[Path]) -> list[Path]:
    """The finished shards of a dataset folder (DIR/shards/*.npz, or DIR itself holding them, or a DAgger run's
    DIR/round_*/shards/*.npz), sorted by name within each folder; a list of folders: all of theirs, in order."""
    if not isinstance(data, (str, Path)):
        folders = [Path(d) for d in data]
        if not folders:
            raise InputError("no dataset folders given")
        return [f for d in folders for f in shard_files(d)]
    data = Path(data)
    if (data / "shards").is_dir():
        dirs = [data / "shards"]
    else:
        rounds = sorted(p / "shards" for p in data.glob("round_*") if (p / "shards").is_dir())
        dirs = rounds or [data]
    files = [p for d in dirs for p in sorted(d.glob(f"*{SUFFIX}")) if not p.name.startswith(".")]
    if not files:
        raise InputError(f"{data}: no teacher shards (expected {data}/shards/*{SUFFIX}; run `pacerplus train collect` first)")
    return files


def file_hash(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()[:16]


def layout_hash() -> str:
    return hashlib.sha256(json.dumps([ROWS_VERSION, layout_signature()]).encode()).hexdigest()[:12]


def teacher_section_of(meta: dict[str, Any]) -> dict[str, Any]:
    """The simulate section the shard's teacher ran with (older shards: rebuilt from their collect config)."""
    if meta.get("teacher_section"):
        return meta["teacher_section"]
    from pacerplus.policy.collect import teacher_section

    return teacher_section(meta.get("collect") or {})


def cached_rows(path: Path, cache: Path) -> tuple[Rows, bool]:
    """The rows of one shard, from the cache when it holds them for this file and layout; (rows, was cached)."""
    path, cache = Path(path), Path(cache)
    key = f"{path.name[:-len(SUFFIX)]}-{file_hash(path)}-{layout_hash()}"
    hit = cache / f"{key}.npz"
    if hit.is_file():
        try:
            with np.load(hit, allow_pickle=False) as z:
                return Rows(**{k: z[k] for k in FIELDS}, item_id=str(z["item_id"])), True
        except (OSError, ValueError, KeyError):
            pass  # a damaged cache file is rebuilt
    rows = shard_rows(path, teacher_section_of(read_meta(path)))
    cache.mkdir(parents=True, exist_ok=True)
    with atomic_path(hit) as tmp, open(tmp, "wb") as f:
        np.savez(f, **{k: getattr(rows, k) for k in FIELDS}, item_id=np.array(rows.item_id))
    return rows, False


def held_out(item_ids: list[str], fraction: float, seed: int) -> list[str]:
    """Items held out for validation: those whose hash of (seed, id) falls below `fraction`; at least one
    when there are two items or more and fraction > 0 (the lowest hash), never all of them."""
    ids = sorted(set(item_ids))
    if fraction <= 0 or len(ids) < 2:
        return []
    u = {i: int(hashlib.sha256(f"{seed}:{i}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF for i in ids}
    out = [i for i in ids if u[i] < fraction] or [min(ids, key=u.__getitem__)]
    if len(out) == len(ids):
        out.remove(max(out, key=u.__getitem__))
    return sorted(out)


@dataclass
class FitData:
    train: Rows
    val: Rows
    train_items: list[str]
    val_items: list[str]
    counts: dict[str, int]  # rows kept / dropped, by kind
    sim_s: float  # simulated seconds of the shards' clean paths
    cached: int  # shards read from the cache


def _cat(parts: list[Rows]) -> Rows:
    if not parts:
        return Rows(np.zeros((0, 0), np.float32), np.zeros((0, 0), np.float32), *(np.zeros(0, t) for t in (bool, bool, np.int8, int)))
    return Rows(*(np.concatenate([getattr(r, k) for r in parts]) for k in FIELDS))


def load_fit_data(data: Path | Sequence[Path], cache: Path, val_fraction: float, seed: int, use_fallback_rows: bool = True) -> FitData:
    """Every shard's rows, filtered (label search failed: dropped; fallback-physics rows: kept unless told)
    and split into training and held-out items."""
    files = shard_files(data)
    per_item: dict[str, Rows] = {}
    counts = {"clean": 0, "branch": 0, "dropped_label_failed": 0, "dropped_fallback": 0, "dropped_fall_recovery": 0}
    sim_s, cached = 0.0, 0
    for path in files:
        meta = read_meta(path)
        sim_s += float(meta.get("cost", {}).get("sim_s", 0.0))
        rows, hit = cached_rows(path, cache)
        cached += hit
        counts["dropped_fall_recovery"] += int(meta.get("cost", {}).get("clean_rows", 0)) - int((~rows.branch).sum())
        keep = rows.label_ok.copy()
        counts["dropped_label_failed"] += int((~keep).sum())
        if not use_fallback_rows:
            fb = keep & (rows.setting > 0)
            counts["dropped_fallback"] += int(fb.sum())
            keep &= ~fb
        counts["clean"] += int((keep & ~rows.branch).sum())
        counts["branch"] += int((keep & rows.branch).sum())
        if len(rows.action) == 0:  # a shard without labelled rows (e.g. a DAgger student that fell at once)
            continue
        kept = Rows(*(getattr(rows, k)[keep] for k in FIELDS))
        name = rows.item_id or path.name[:-len(SUFFIX)]
        # an item labelled in several shards (DAgger rounds): its rows together, held out or trained on as one
        per_item[name] = _cat([per_item[name], kept]) if name in per_item else kept
    val_items = held_out(list(per_item), val_fraction, seed)
    train_items = [i for i in sorted(per_item) if i not in val_items]
    return FitData(_cat([per_item[i] for i in train_items]), _cat([per_item[i] for i in val_items]), train_items, val_items,
                   counts, sim_s, cached)
