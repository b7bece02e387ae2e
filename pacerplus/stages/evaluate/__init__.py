"""The `evaluate` stage (per segment): score every pedestrian's rows against its reference.

Rows: kinematic, interpolated, physics_full, physics_masked (baselines.py); reference: the log's
ground truth, else its lidar keypoint labels, else the tracked reference (references.py); metrics
as defined in docs/CONVENTIONS.md (metrics.py). Writes metrics.parquet (one row per pedestrian x
row x joint set), table.md / .csv / .tex, tables.json (for the report), <ped>/curves.npz and
evaluate.json (what was scored against what, what was left out and why). docs/stages/evaluate.md.
"""

from pacerplus.core.catalogue import (
    EVAL_CURVES,
    EVAL_SUMMARY,
    EVAL_TABLE_CSV,
    EVAL_TABLE_MD,
    EVAL_TABLE_TEX,
    EVAL_TABLES,
    HEIGHTGRID,
    MASK,
    METRICS,
    REFERENCE,
    SEGMENT,
    SIM,
)
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.evaluate.settings import EvaluateSettings

STAGE = StageDeclaration(
    name="evaluate",
    per_pedestrian=False,
    settings=EvaluateSettings,
    reads=(SEGMENT, HEIGHTGRID, REFERENCE, MASK, SIM),
    writes=(METRICS, EVAL_TABLE_MD, EVAL_TABLE_CSV, EVAL_TABLE_TEX, EVAL_TABLES, EVAL_SUMMARY, EVAL_CURVES),
    run="pacerplus.stages.evaluate.stage:run",
    mem_mb=1500,
)

__all__ = ["STAGE"]
