"""The evaluate stage: read every pedestrian's rows and references -> score -> write the tables.

`evaluate_segment` is the compute part: arrays and dataclasses in (SegmentInputs), the records,
curves, tables and summaries out (EvaluateResult); `run` reads its inputs and writes its result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from pacerplus.body.feet import CONTACT_HEIGHT
from pacerplus.core.artefacts import provenance, write_bytes, write_json, write_npz, write_parquet
from pacerplus.core.catalogue import (
    EVAL_CURVES,
    EVAL_SUMMARY,
    EVAL_TABLE_CSV,
    EVAL_TABLE_MD,
    EVAL_TABLE_TEX,
    EVAL_TABLES,
    METRICS,
    REFERENCE,
    SEGMENT,
    read_segment,
)
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.settings import RunSettings
from pacerplus.core.stage import StageContext
from pacerplus.stages.evaluate.baselines import ROWS
from pacerplus.stages.evaluate.inputs import (
    FPS,
    PedestrianData,
    left_out_pedestrians,
    list_pedestrians,
    read_pedestrian,
    read_terrain,
)
from pacerplus.stages.evaluate.scoring import FOOT_COLUMNS, FootContext, score_pedestrian
from pacerplus.stages.evaluate.settings import EvaluateSettings
from pacerplus.stages.evaluate.tables import (
    build_tables,
    rows_left_out_note,
    table_rows,
    to_csv,
    to_json,
    to_latex,
    to_markdown,
)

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
class SegmentInputs:
    """What evaluate scores in one segment (read by `read_inputs`)."""

    segment: str
    pedestrians: list[PedestrianData]  # those with a reference, in order
    terrain: HeightGrid
    terrain_label: str  # where the terrain came from (evaluate.json `terrain`)
    listed: list[Any] | None  # the pedestrians ingest's segment.json lists (None without it)
    only: list[str] | None  # run.pedestrians, when it restricts the run
    left_out: dict[str, str]  # pedestrians listed but not scored -> the artefact each lacks


@dataclass(frozen=True)
class EvaluateResult:
    records: list[dict[str, Any]]  # metrics.parquet rows (PARQUET_SCHEMA)
    curves: dict[str, dict[str, np.ndarray]]  # pedestrian -> per-frame errors (curves.npz)
    markdown: str  # table.md
    csv: str  # table.csv
    latex: str  # table.tex
    tables: dict[str, Any]  # tables.json without provenance
    summary: dict[str, Any]  # evaluate.json without provenance


def read_inputs(ctx: StageContext, s: EvaluateSettings) -> SegmentInputs:
    seg_dir = ctx.segment_dir
    only = list(ctx.settings(RunSettings, "run").pedestrians) or None
    peds = list_pedestrians(seg_dir, only)
    left_out = left_out_pedestrians(seg_dir, peds, only)
    has_segment = SEGMENT.path(seg_dir).exists()
    if not peds and not has_segment:
        raise InputError(f"{seg_dir / REFERENCE.stage}: no pedestrian has a {REFERENCE.name} to evaluate")
    terrain, terrain_label = read_terrain(seg_dir, ctx.log_dir, ctx.segment)
    data = [read_pedestrian(seg_dir, ctx.log_dir, ctx.segment, ped, s.reference) for ped in peds]
    listed = read_segment(seg_dir).get("pedestrians", []) if has_segment else None
    return SegmentInputs(ctx.segment, data, terrain, terrain_label, listed, only, left_out)


def empty_result(segment: str, listed: list[Any] | None, only: list[str] | None, left_out: dict[str, str]) -> str:
    """What table.md says when no pedestrian is scored: an empty segment is a result, not a failure."""
    if not listed:
        return f"Segment {segment} has no pedestrians (ingest/segment.json lists none): nothing to evaluate."
    if only and not left_out:
        return f"None of the pedestrians asked for (run.pedestrians: {', '.join(only)}) is in segment {segment}."
    return "No pedestrian could be scored (see 'Not evaluated' below)."


def evaluate_segment(inputs: SegmentInputs, s: EvaluateSettings, contact_height: float = CONTACT_HEIGHT) -> EvaluateResult:
    """Score every pedestrian's rows (metrics: docs/CONVENTIONS.md) and build the tables; `contact_height`:
    run.contact_height, the foot contact threshold simulate uses too."""
    feet = FootContext(inputs.terrain, contact_height, s.fall_height)
    records: list[dict[str, Any]] = []
    curves: dict[str, dict[str, np.ndarray]] = {}
    summary_peds: dict[str, Any] = {}
    for data in inputs.pedestrians:
        score = score_pedestrian(data, [r for r in ROWS if r in s.baselines], feet, s.reference)
        records += [{"segment": inputs.segment, **r} for r in score.records]
        curves[data.pedestrian] = score.curves
        summary_peds[data.pedestrian] = {
            "reference": score.reference.kind,
            "reference_joints": score.reference.joints_label,
            "n_frames": score.n_frames,
            "missing_rows": score.missing_rows,
        }
    rows = table_rows(records, s.baselines) if records else []
    tables = build_tables(records, rows)
    title = f"pacerplus evaluation: segment {inputs.segment}"
    rows_left_out = [r for r in s.baselines if r not in rows] if records else []
    empty = empty_result(inputs.segment, inputs.listed, inputs.only, inputs.left_out)
    markdown = to_markdown(tables, title, empty)
    rows_note = rows_left_out_note(rows_left_out, {p: v["missing_rows"] for p, v in summary_peds.items()})
    markdown += rows_note
    notes = ([] if tables else [empty]) + rows_note.splitlines()
    if inputs.left_out:
        not_evaluated = "Not evaluated: " + "; ".join(f"{p} ({why})" for p, why in inputs.left_out.items())
        markdown += "\n" + not_evaluated + "\n"
        notes.append(not_evaluated)
    summary = {
        "segment": inputs.segment,
        "fps": FPS,
        "terrain": inputs.terrain_label,
        "rows": rows,
        "rows_left_out": rows_left_out,
        "pedestrians": summary_peds,
        "pedestrians_left_out": inputs.left_out,
        "contact_height_m": contact_height,
        "fall_height_m": s.fall_height,
    }
    return EvaluateResult(records, curves, markdown, to_csv(tables), to_latex(tables),
                          {"title": title, "tables": to_json(tables), "notes": notes}, summary)


def write_result(ctx: StageContext, result: EvaluateResult) -> None:
    prov = provenance(ctx.config, ctx.seed)
    for ped, curves in result.curves.items():
        write_npz(ctx.path(EVAL_CURVES, ped), meta={**prov, "pedestrian": ped, "fps": FPS, "units": "m"}, **curves)
    write_parquet(ctx.path(METRICS), pa.Table.from_pylist(result.records, schema=PARQUET_SCHEMA), meta=prov)
    write_bytes(ctx.path(EVAL_TABLE_MD), result.markdown.encode())
    write_bytes(ctx.path(EVAL_TABLE_CSV), result.csv.encode())
    write_bytes(ctx.path(EVAL_TABLE_TEX), result.latex.encode())
    write_json(ctx.path(EVAL_TABLES), {**prov, **result.tables}, schema=EVAL_TABLES.schema)
    write_json(ctx.path(EVAL_SUMMARY), {**prov, **result.summary}, schema=EVAL_SUMMARY.schema)


def run(ctx: StageContext) -> None:
    s = ctx.settings(EvaluateSettings)
    write_result(ctx, evaluate_segment(read_inputs(ctx, s), s, ctx.settings(RunSettings, "run").contact_height))
