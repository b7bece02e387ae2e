"""The `evaluate` stage (per segment): score every pedestrian's rows against its reference.

Writes under RUN/<segment>/evaluate/:
- `metrics.parquet`: one row per pedestrian x row x joint set (columns: PARQUET_SCHEMA,
  millimetres as named), metadata with provenance;
- `table.md`, `table.csv`, `table.tex`: the main and the tracked/infilled tables;
- `tables.json`: the same tables as captions, headers and formatted cells (the report renders it);
- `<ped>/curves.npz`: per-frame G-MPJPE and MPJPE of every row (m), for the report;
- `evaluate.json`: what was scored against what, which rows were left out and why, and
  `pedestrians_left_out`: the pedestrians ingest lists that have no reference (e.g. a failed
  keypoints job), each with the artefact it lacks; table.md ends with the same list.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pyarrow as pa

from pacerplus.core.artefacts import provenance, read_json, write_bytes, write_json, write_npz, write_parquet
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component
from pacerplus.core.stage import StageContext
from pacerplus.stages.evaluate.baselines import ROWS
from pacerplus.stages.evaluate.inputs import left_out_pedestrians, list_pedestrians, read_pedestrian, read_terrain
from pacerplus.stages.evaluate.scoring import FOOT_COLUMNS, FootContext, score_pedestrian
from pacerplus.stages.evaluate.tables import (
    build_tables,
    rows_left_out_note,
    table_rows,
    to_csv,
    to_json,
    to_latex,
    to_markdown,
)

PER_PEDESTRIAN = False
SUMMARY_SCHEMA = "artefacts/evaluate.schema.json"
TABLES_SCHEMA = "artefacts/evaluate_tables.schema.json"

PARQUET_SCHEMA = pa.schema(
    [
        ("segment", pa.string()),
        ("pedestrian", pa.string()),
        ("row", pa.string()),
        ("joints", pa.string()),
        ("reference", pa.string()),
        ("reference_joints", pa.string()),
        ("fps", pa.float64()),
        ("n_frames", pa.int64()),
        ("n_joint_frames", pa.int64()),
        *[(c, pa.float64()) for c in ("mpjpe_mm", "g_mpjpe_mm", "pa_mpjpe_mm", "vel_mm", "accel_mm", "jitter_mm")],
        *[(c, pa.float64()) for c in FOOT_COLUMNS],
        ("fall_frames", pa.int64()),
        ("fell", pa.bool_()),
    ]
)


@dataclass(frozen=True)
class EvaluateConfig:
    rows: tuple[str, ...]
    reference: str
    contact_height: float
    fall_height: float

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> "EvaluateConfig":
        sec = config["evaluate"]
        return cls(tuple(sec["baselines"]), sec["reference"], float(sec["contact_height"]), float(sec["fall_height"]))


def run(ctx: StageContext) -> None:
    cfg = EvaluateConfig.from_config(ctx.config)
    seg_dir = ctx.segment_dir
    only = ctx.config["run"].get("pedestrians") or None
    peds = list_pedestrians(seg_dir, only)
    left_out = left_out_pedestrians(seg_dir, peds, only)
    seg_json = seg_dir / "ingest" / "segment.json"
    if not peds and not seg_json.exists():
        raise InputError(f"{seg_dir / 'pose3d'}: no pedestrian has a reference.npz to evaluate")
    terrain, terrain_label = read_terrain(seg_dir, ctx.log_dir, ctx.segment)
    feet = FootContext(terrain, cfg.contact_height, cfg.fall_height)
    prov = provenance(ctx.config, ctx.seed)
    records: list[dict[str, Any]] = []
    summary_peds: dict[str, Any] = {}
    for ped in peds:
        data = read_pedestrian(seg_dir, ctx.log_dir, ctx.segment, ped)
        score = score_pedestrian(data, seg_dir, [r for r in ROWS if r in cfg.rows], feet, cfg.reference)
        records += [{"segment": ctx.segment, **r} for r in score.records]
        write_npz(ctx.out_dir / path_component(ped) / "curves.npz", meta={**prov, "pedestrian": ped, "fps": 30.0, "units": "m"}, **score.curves)
        summary_peds[ped] = {
            "reference": score.reference.kind,
            "reference_joints": score.reference.joints_label,
            "n_frames": score.n_frames,
            "missing_rows": score.missing_rows,
        }
    rows = table_rows(records, cfg.rows) if records else []
    tables = build_tables(records, rows)
    title = f"pacerplus evaluation: segment {ctx.segment}"
    write_parquet(ctx.out_dir / "metrics.parquet", pa.Table.from_pylist(records, schema=PARQUET_SCHEMA), meta=prov)
    rows_left_out = [r for r in cfg.rows if r not in rows] if records else []
    empty = empty_result(seg_dir, ctx.segment, only, left_out)
    markdown = to_markdown(tables, title, empty)
    rows_note = rows_left_out_note(rows_left_out, {p: v["missing_rows"] for p, v in summary_peds.items()})
    markdown += rows_note
    notes = ([] if tables else [empty]) + rows_note.splitlines()
    if left_out:
        not_evaluated = "Not evaluated: " + "; ".join(f"{p} ({why})" for p, why in left_out.items())
        markdown += "\n" + not_evaluated + "\n"
        notes.append(not_evaluated)
    write_bytes(ctx.out_dir / "table.md", markdown.encode())
    write_bytes(ctx.out_dir / "table.csv", to_csv(tables).encode())
    write_bytes(ctx.out_dir / "table.tex", to_latex(tables).encode())
    write_json(ctx.out_dir / "tables.json", {**prov, "title": title, "tables": to_json(tables), "notes": notes}, schema=TABLES_SCHEMA)
    summary = {
        **prov,
        "segment": ctx.segment,
        "fps": 30.0,
        "terrain": terrain_label,
        "rows": rows,
        "rows_left_out": rows_left_out,
        "pedestrians": summary_peds,
        "pedestrians_left_out": left_out,
        "contact_height_m": cfg.contact_height,
        "fall_height_m": cfg.fall_height,
    }
    write_json(ctx.out_dir / "evaluate.json", summary, schema=SUMMARY_SCHEMA)


def empty_result(seg_dir: Path, segment: str, only: list[str] | None, left_out: dict[str, str]) -> str:
    """What table.md says when no pedestrian is scored: an empty segment is a result, not a failure."""
    listed = read_json(seg_dir / "ingest" / "segment.json").get("pedestrians", []) if (seg_dir / "ingest" / "segment.json").exists() else []
    if not listed:
        return f"Segment {segment} has no pedestrians (ingest/segment.json lists none): nothing to evaluate."
    if only and not left_out:
        return f"None of the pedestrians asked for (run.pedestrians: {', '.join(only)}) is in segment {segment}."
    return "No pedestrian could be scored (see 'Not evaluated' below)."


__all__ = ["PER_PEDESTRIAN", "EvaluateConfig", "run"]
