"""Teacher-dataset shards: one compressed .npz per corpus item, written atomically, named by item id.

A shard holds raw physics, not observations (so the observation layout can change without
recollecting): the item's reference arrays (`ref_*`), the clean path (`clean_*`: the full
physics state at each 30 Hz frame from the start frame, the ctrl executed from it, which setting
simulated it, the fall flag) and the noisy branches (`branch_*`, see `teacher.Branches`), plus a
JSON metadata string `__meta__` (format, item spec, settings, costs). `pacerplus train collect`
skips items whose shard exists, so a killed run resumes and a larger `--items` grows the set.
"""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

import numpy as np

from pacerplus.core.artefacts import atomic_path, read_json, write_json
from pacerplus.core.errors import ConfigError, InputError

FORMAT = "pacerplus-teacher-shard"
VERSION = 1
SUFFIX = ".npz"


def shard_path(out: Path, item_id: str) -> Path:
    return Path(out) / "shards" / f"{item_id}{SUFFIX}"


def shard_ids(out: Path) -> set[str]:
    """Ids of the items with a finished shard under `out`."""
    d = Path(out) / "shards"
    return {p.name[: -len(SUFFIX)] for p in d.glob(f"*{SUFFIX}")} if d.is_dir() else set()


def write_shard(path: Path, arrays: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write arrays + metadata as a compressed .npz (tmp file + rename: never a partial shard)."""
    buf = io.BytesIO()
    payload = {k: np.asarray(v) for k, v in sorted(arrays.items())}
    payload["__meta__"] = np.array(json.dumps({"format": FORMAT, "version": VERSION, **meta}, sort_keys=True))
    np.savez_compressed(buf, **payload)
    with atomic_path(path) as tmp:
        tmp.write_bytes(buf.getvalue())
    return Path(path)


def read_shard(path: Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and metadata of a shard; InputError if it is not one."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
            meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not a readable teacher shard ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise InputError(f"{path}: not a teacher shard (format {meta.get('format')!r}, expected {FORMAT!r})")
    return arrays, meta


def read_meta(path: Path) -> dict[str, Any]:
    """Only the metadata of a shard (the arrays stay on disk)."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"]))
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{path}: not a readable teacher shard ({exc})") from exc
    if meta.get("format") != FORMAT:
        raise InputError(f"{path}: not a teacher shard (format {meta.get('format')!r}, expected {FORMAT!r})")
    return meta


def pin_config(path: Path, fingerprint: str, record: dict[str, Any], started_with: str) -> None:
    """Record the config (`record`, with its `fingerprint`) in `path`, or refuse a folder that
    `started_with` another one (a data folder grows under one config only)."""
    if path.exists():
        old = read_json(path)
        if old.get("fingerprint") != fingerprint:
            raise ConfigError(f"{path.parent}: {started_with} (fingerprint {old.get('fingerprint')}, this one "
                              f"{fingerprint}); use a new --out or the config in {path}")
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json(path, {"fingerprint": fingerprint, **record})
