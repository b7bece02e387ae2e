"""Atomic, provenance-stamped artefact writing (docs/CONVENTIONS.md, 'Artefacts').

Every writer goes to a temporary name in the destination folder, then renames, so a killed run
never leaves a half-written file under the final name.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import os
import tempfile
import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from pacerplus import __version__
from pacerplus.core.config import config_hash, validate
from pacerplus.core.errors import InputError


def _current_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_UMASK = _current_umask()


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside `path`; rename it onto `path` if the block succeeds."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    os.chmod(tmp_path, 0o666 & ~_UMASK)  # mkstemp makes 0600; artefacts are ordinary files
    try:
        yield tmp_path
        os.replace(tmp_path, path)
    except OSError as exc:
        if exc.filename is None:  # a write through a file object names no file: name the artefact
            raise OSError(exc.errno, exc.strerror, str(path)) from exc
        raise
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


def write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def provenance(config: dict[str, Any] | None, seed: int | None = None) -> dict[str, Any]:
    """The stamp every artefact carries: software version, config hash and seed."""
    if seed is None and config is not None:
        seed = int(config.get("run", {}).get("seed", 0))
    return {
        "software_version": __version__,
        "config_hash": config_hash(config) if config is not None else None,
        "seed": seed,
    }


def write_json(path: str | Path, data: dict[str, Any], schema: str | None = None) -> Path:
    """Write JSON (sorted keys, stable), validating against data_schemas/`schema` first."""
    if schema is not None:
        validate(data, schema, str(path))
    text = json.dumps(data, indent=2, sort_keys=True, default=_json_default) + "\n"
    return write_bytes(path, text.encode())


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def read_json(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from exc


def write_npz(path: str | Path, meta: dict[str, Any] | None = None, **arrays: np.ndarray) -> Path:
    """Write arrays to .npz (uncompressed, deterministic); `meta` is stored as a JSON string '__meta__'."""
    buf = io.BytesIO()
    payload = {k: np.asarray(v) for k, v in sorted(arrays.items())}
    if meta is not None:
        payload["__meta__"] = np.array(json.dumps(meta, sort_keys=True, default=_json_default))
    np.savez(buf, **payload)
    return write_bytes(path, _zip_fixed_dates(buf.getvalue()))


def _zip_fixed_dates(data: bytes) -> bytes:
    """np.savez stamps zip entries with the current time; rewrite them with a fixed date."""
    import zipfile

    src = zipfile.ZipFile(io.BytesIO(data))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as dst:
        for info in src.infolist():
            fixed = zipfile.ZipInfo(info.filename, date_time=(1980, 1, 1, 0, 0, 0))
            fixed.external_attr = info.external_attr
            dst.writestr(fixed, src.read(info.filename))
    return out.getvalue()


def read_npz(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Arrays and metadata from an .npz written by `write_npz`."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    if path.is_file() and path.stat().st_size == 0:
        raise InputError(f"{path}: not a readable .npz (empty file)")
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files if k != "__meta__"}
            meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        # ValueError covers a bad __meta__ (json.JSONDecodeError) and pickled arrays.
        raise InputError(f"{path}: not a readable .npz (truncated or corrupt: {exc})") from exc
    return arrays, meta


def write_parquet(path: str | Path, table: pa.Table, meta: dict[str, Any] | None = None) -> Path:
    """Write a Parquet table atomically; `meta` goes into the schema metadata as JSON."""
    if meta is not None:
        md = dict(table.schema.metadata or {})
        md[b"pacerplus"] = json.dumps(meta, sort_keys=True, default=_json_default).encode()
        table = table.replace_schema_metadata(md)
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")
    return Path(path)


def read_parquet(path: str | Path, columns: list[str] | None = None) -> pa.Table:
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        return pq.read_table(path, columns=columns)
    except (pa.ArrowInvalid, OSError) as exc:
        raise InputError(f"{path}: not a readable Parquet file ({exc})") from exc


def parquet_meta(table: pa.Table) -> dict[str, Any]:
    md = table.schema.metadata or {}
    raw = md.get(b"pacerplus")
    return json.loads(raw) if raw else {}


def write_csv(path: str | Path, fields: list[str], rows: list[dict[str, Any]]) -> Path:
    """Write rows as CSV with a header (floats to 6 significant digits), atomically."""
    with atomic_path(path) as tmp, open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for row in rows:
            w.writerow({k: (f"{row[k]:.6g}" if isinstance(row[k], float) else row[k]) for k in fields})
    return Path(path)


def write_png(path: str | Path, rgb: np.ndarray) -> Path:
    """Write an RGB uint8 image [H, W, 3] as PNG."""
    import cv2

    ok, enc = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(rgb), cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError(f"{path}: PNG encoding failed")
    return write_bytes(path, enc.tobytes())


def save_figure(path: str | Path, fig: Any, dpi: int = 100) -> Path:
    """Save a matplotlib figure as PNG atomically (fixed metadata for byte-identical output)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return write_bytes(path, buf.getvalue())


def file_sha256(path: str | Path) -> str:
    """sha256 hex digest of a file, read in 1 MiB chunks (model files are checked with it)."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def json_safe(x: Any) -> Any:
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {k: json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [json_safe(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x
