"""Test helper: a run folder's artefacts as comparable bytes (config hash taken out)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq


def artefact_paths(run_dir: Path) -> list[Path]:
    """Every artefact file under RUN/<segment>/ (not Snakemake metadata, logs or benchmarks), sorted."""
    return [p for p in sorted(run_dir.rglob("*"))
            if p.is_file() and p.relative_to(run_dir).parts[0] not in (".snakemake", "logs", "benchmarks")]


def run_artefacts(run_dir: Path) -> dict[str, bytes]:
    """Every artefact (`artefact_paths`) as comparable bytes, by path relative to the run folder."""
    return {str(p.relative_to(run_dir)): normalised_bytes(p) for p in artefact_paths(run_dir)}


def normalised_bytes(path: Path) -> bytes:
    """File bytes, with the config hash taken out of JSON, .npz and Parquet provenance: other engineers
    edit configs/default.yaml while tests run, which changes the hash but nothing else."""
    if path.suffix == ".json":
        data = json.loads(path.read_text())
        data.pop("config_hash", None)
        return json.dumps(data, sort_keys=True).encode()
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["__meta__"])) if "__meta__" in z.files else {}
            meta.pop("config_hash", None)
            arrays = [(k, str(z[k].dtype), z[k].shape, z[k].tobytes()) for k in sorted(z.files) if k != "__meta__"]
        return repr((arrays, json.dumps(meta, sort_keys=True))).encode()
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {}).get(b"pacerplus", b"{}"))
        meta.pop("config_hash", None)
        return json.dumps([table.replace_schema_metadata(None).to_pylist(), meta], sort_keys=True, default=str).encode()
    return path.read_bytes()
