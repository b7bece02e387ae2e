"""Test helper: a run folder's artefacts as comparable bytes (config hash taken out)."""

from __future__ import annotations

import json
from pathlib import Path

import pyarrow.parquet as pq


def run_artefacts(run_dir: Path) -> dict[str, bytes]:
    """Every artefact under RUN/<segment>/ (not Snakemake metadata, logs or benchmarks)."""
    out = {}
    for p in sorted(run_dir.rglob("*")):
        rel = p.relative_to(run_dir)
        if p.is_file() and rel.parts[0] not in (".snakemake", "logs", "benchmarks"):
            out[str(rel)] = normalised_bytes(p)
    return out


def normalised_bytes(path: Path) -> bytes:
    """File bytes, with the config hash taken out of JSON and Parquet provenance: other engineers
    edit configs/default.yaml while tests run, which changes the hash but nothing else."""
    if path.suffix == ".json":
        data = json.loads(path.read_text())
        data.pop("config_hash", None)
        return json.dumps(data, sort_keys=True).encode()
    if path.suffix == ".parquet":
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {}).get(b"pacerplus", b"{}"))
        meta.pop("config_hash", None)
        return json.dumps([table.replace_schema_metadata(None).to_pylist(), meta], sort_keys=True, default=str).encode()
    return path.read_bytes()
