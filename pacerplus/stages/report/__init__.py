"""The `report` stage (per segment): one self-contained HTML page of a segment's results.

Reads evaluate's tables, summary, metrics and curves, plus the pose3d, masks, simulate, keypoints
and terrain artefacts (and the log's camera images and ground truth when present). Writes
index.html (tables; terrain map with trajectories; per pedestrian the side-by-side video, mask heat
map, confidence curves, error-over-time plots, keypoint thumbnails; pictures embedded, no script),
the figures as assets/*.png, assets/<ped>_side_by_side.mp4, evaluate's tables copied beside the
page, and report.json (provenance, what was written). Edits `pacerplus animate` made of the run's
pedestrians (RUN/<segment>/animate/*/) get their own section: original and edited metrics side by side
with the edit's original_vs_edited.mp4, copied to assets/edits/. docs/stages/report.md.
"""

from pacerplus.core.catalogue import (
    EVAL_CURVES,
    EVAL_SUMMARY,
    EVAL_TABLE_CSV,
    EVAL_TABLE_MD,
    EVAL_TABLE_TEX,
    EVAL_TABLES,
    FRAMES,
    HEIGHTGRID,
    KEYPOINT_OVERLAY,
    KEYPOINTS,
    MASK,
    METRICS,
    REFERENCE,
    REPORT,
    REPORT_CONFIDENCE_PNG,
    REPORT_EDIT_VIDEO,
    REPORT_ERRORS_PNG,
    REPORT_JSON,
    REPORT_MASK_PNG,
    REPORT_TABLE_CSV,
    REPORT_TABLE_MD,
    REPORT_TABLE_TEX,
    REPORT_TERRAIN_PNG,
    REPORT_VIDEO,
    SEGMENT,
    SIM,
)
from pacerplus.core.stage import StageDeclaration
from pacerplus.stages.report.settings import ReportSettings

STAGE = StageDeclaration(
    name="report",
    per_pedestrian=False,
    settings=ReportSettings,
    reads=(METRICS, EVAL_TABLE_MD, EVAL_TABLE_CSV, EVAL_TABLE_TEX, EVAL_TABLES, EVAL_SUMMARY, EVAL_CURVES,
           SEGMENT, FRAMES, HEIGHTGRID, KEYPOINTS, KEYPOINT_OVERLAY, REFERENCE, MASK, SIM),
    writes=(REPORT, REPORT_JSON, REPORT_TABLE_MD, REPORT_TABLE_CSV, REPORT_TABLE_TEX, REPORT_TERRAIN_PNG,
            REPORT_MASK_PNG, REPORT_CONFIDENCE_PNG, REPORT_ERRORS_PNG, REPORT_VIDEO, REPORT_EDIT_VIDEO),
    run="pacerplus.stages.report.stage:run",
    mem_mb=2000,
)

__all__ = ["STAGE"]
