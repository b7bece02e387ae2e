"""Per-pedestrian records -> the tables users cite, as Markdown, CSV and LaTeX (booktabs).

One main table (whole body, joints `all`) and one split table (tracked vs infilled joints) per
reference kind; every caption states the reference, the joints, the frame rate and how many
pedestrians and frames it averages (mean over pedestrians, NaN-skipping; "n/a" where no
pedestrian had a value).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from pacerplus.stages.evaluate.baselines import ROW_LABELS
from pacerplus.stages.evaluate.inputs import FPS

# (record column, header, decimals)
MAIN_COLUMNS = (
    ("mpjpe_mm", "MPJPE", 1),
    ("g_mpjpe_mm", "G-MPJPE", 1),
    ("pa_mpjpe_mm", "PA-MPJPE", 1),
    ("vel_mm", "Vel", 2),
    ("accel_mm", "Accel", 2),
    ("jitter_mm", "Jitter", 2),
    ("fs_mm", "FS", 2),
    ("fl_mm", "FL", 2),
    ("float_mm", "Float", 1),
    ("traj_m", "Traj (m)", 3),
    ("fall_frames", "Fall frames", 0),
    ("no_fall_pct", "No fall (%)", 0),
)
SPLIT_METRICS = (("mpjpe_mm", "MPJPE", 1), ("g_mpjpe_mm", "G-MPJPE", 1), ("pa_mpjpe_mm", "PA-MPJPE", 1), ("accel_mm", "Accel", 2))
UNITS = "MPJPE, G-MPJPE, PA-MPJPE, Float in mm; Vel, FS in mm/frame; Accel, Jitter in mm/frame^2; FL in mm; Traj in m"
REFERENCE_LABELS = {
    "ground_truth": "synthetic ground truth",
    "lidar_hkp": "Waymo lidar_hkp 3D keypoint labels",
    "tracked": "the tracked pose3d reference",
}
CSV_COLUMNS = (
    "table", "reference", "reference_joints", "fps", "row", "joints", "n_pedestrians", "n_frames",
    *[c for c, _, _ in MAIN_COLUMNS],
)


@dataclass(frozen=True)
class Table:
    name: str  # "main" or "split"
    reference: str
    caption: str
    header: list[str]
    rows: list[list[str]]
    values: list[dict[str, Any]]  # the aggregated numbers behind `rows` (for CSV)


def table_rows(records: list[dict[str, Any]], wanted: tuple[str, ...] | list[str]) -> list[str]:
    """Rows (in `wanted` order) that every scored pedestrian has, so a table compares like with like."""
    peds = {(r.get("segment"), r["pedestrian"]) for r in records}
    have = {(r.get("segment"), r["pedestrian"], r["row"]) for r in records}
    return [row for row in wanted if all((seg, ped, row) in have for seg, ped in peds)]


def _mean(values: list[float]) -> float:
    arr = np.array([v for v in values if v is not None and not math.isnan(v)], dtype=float)
    return float(arr.mean()) if len(arr) else float("nan")


def fmt(value: float, decimals: int) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    return f"{value:.{decimals}f}"


def aggregate(records: list[dict[str, Any]], row: str, joints: str) -> dict[str, Any]:
    """Mean over pedestrians of one row's records on one joint set."""
    recs = [r for r in records if r["row"] == row and r["joints"] == joints]
    out: dict[str, Any] = {
        "row": row,
        "joints": joints,
        "n_pedestrians": len(recs),
        "n_frames": int(sum(r["n_frames"] for r in recs)),
    }
    for col, _, _ in MAIN_COLUMNS:
        if col == "fall_frames":
            out[col] = float(sum(r[col] for r in recs)) if joints == "all" and recs else float("nan")
        elif col == "no_fall_pct":
            out[col] = 100.0 * float(np.mean([not r["fell"] for r in recs])) if joints == "all" and recs else float("nan")
        else:
            out[col] = _mean([r[col] for r in recs])
    return out


def _caption(kind: str, joints_labels: list[str], n_ped: int, n_frames: int, what: str) -> str:
    joints = "; ".join(sorted(set(joints_labels)))
    return (
        f"{what}. Reference: {REFERENCE_LABELS.get(kind, kind)}. Joints: {joints}. "
        f"Frame rate: {FPS:.0f} Hz. Mean over {n_ped} pedestrian(s), {n_frames} frames each row. {UNITS}."
    )


def build_tables(records: list[dict[str, Any]], rows: list[str]) -> list[Table]:
    """Main and split tables, one pair per reference kind present in `records`."""
    tables: list[Table] = []
    for kind in sorted({r["reference"] for r in records}):
        recs = [r for r in records if r["reference"] == kind]
        present = [row for row in rows if any(r["row"] == row for r in recs)]
        labels = [r["reference_joints"] for r in recs]
        peds = sorted({(r.get("segment", ""), r["pedestrian"]) for r in recs})
        n_frames = sum({(r.get("segment", ""), r["pedestrian"]): r["n_frames"] for r in recs}.values())
        main_vals = [aggregate(recs, row, "all") for row in present]
        tables.append(
            Table(
                "main",
                kind,
                _caption(kind, labels, len(peds), n_frames, "Whole-body metrics, rows on the same pedestrians and frames"),
                ["Method", *[h for _, h, _ in MAIN_COLUMNS]],
                [[ROW_LABELS.get(v["row"], v["row"]), *[fmt(v[c], d) for c, _, d in MAIN_COLUMNS]] for v in main_vals],
                [{**v, "table": "main", "reference": kind} for v in main_vals],
            )
        )
        if any(r["joints"] != "all" for r in recs):
            split_vals = {(row, js): aggregate(recs, row, js) for row in present for js in ("tracked", "infilled")}
            header = ["Method", *[f"{h} {js}" for _, h, _ in SPLIT_METRICS for js in ("tracked", "infilled")]]
            body = [
                [ROW_LABELS.get(row, row), *[fmt(split_vals[(row, js)][c], d) for c, _, d in SPLIT_METRICS for js in ("tracked", "infilled")]]
                for row in present
            ]
            tables.append(
                Table(
                    "split",
                    kind,
                    _caption(kind, labels, len(peds), n_frames, "Tracked (mask = 1) vs infilled (mask = 0) joints"),
                    header,
                    body,
                    [{**v, "table": "split", "reference": kind} for v in split_vals.values()],
                )
            )
    for t in tables:
        for v in t.values:
            v["reference_joints"] = "; ".join(sorted({r["reference_joints"] for r in records if r["reference"] == t.reference}))
            v["fps"] = FPS
    return tables


def rows_left_out_note(left_out: list[str], missing: dict[str, dict[str, str]]) -> str:
    """Markdown lines naming each wanted row the tables leave out and, per pedestrian, why
    (`missing`: pedestrian -> row -> reason); '' when none is left out."""
    if not left_out:
        return ""
    lines = ["Rows left out (a table row compares the same pedestrians, so a row some pedestrian lacks is not shown; "
             "metrics.parquet keeps the others' values):"]
    for row in left_out:
        why = "; ".join(f"{ped}: {m[row]}" for ped, m in sorted(missing.items()) if row in m) or "not computed"
        lines.append(f"- {ROW_LABELS.get(row, row)} (`{row}`): {why}")
    return "\n".join(lines) + "\n"


def to_markdown(tables: list[Table], title: str, empty: str = "No pedestrian could be scored.") -> str:
    out = [f"# {title}", ""]
    if not tables:
        out += [empty, ""]
    for t in tables:
        out += [f"**{t.caption}**", ""]
        out.append("| " + " | ".join(t.header) + " |")
        out.append("|" + "|".join([":---"] + ["---:"] * (len(t.header) - 1)) + "|")
        out += ["| " + " | ".join(r) + " |" for r in t.rows]
        out.append("")
    return "\n".join(out)


def to_csv(tables: list[Table]) -> str:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=list(CSV_COLUMNS), lineterminator="\n", extrasaction="ignore")
    writer.writeheader()
    for t in tables:
        for v in t.values:
            writer.writerow({k: _csv_value(x) for k, x in v.items()})
    return buf.getvalue()


def _csv_value(x: Any) -> Any:
    """Floats rounded to 4 decimals (hides 1e-14 round-off); NaN as an empty cell."""
    if isinstance(x, float):
        return "" if math.isnan(x) else round(x, 4) + 0.0
    return x


def latex_escape(text: str) -> str:
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#"), ("^2", r"$^2$")):
        text = text.replace(a, b)
    return text


def to_latex(tables: list[Table]) -> str:
    """Booktabs tables (needs \\usepackage{booktabs})."""
    out = ["% generated by pacerplus evaluate; needs \\usepackage{booktabs}"]
    for t in tables:
        out += [
            "\\begin{table}[t]",
            "\\centering",
            "\\small",
            f"\\caption{{{latex_escape(t.caption)}}}",
            f"\\label{{tab:{t.name}_{t.reference}}}",
            "\\begin{tabular}{l" + "r" * (len(t.header) - 1) + "}",
            "\\toprule",
            " & ".join(latex_escape(h) for h in t.header) + " \\\\",
            "\\midrule",
            *[" & ".join(latex_escape(c) for c in r) + " \\\\" for r in t.rows],
            "\\bottomrule",
            "\\end{tabular}",
            "\\end{table}",
            "",
        ]
    return "\n".join(out)


def to_json(tables: list[Table]) -> list[dict[str, Any]]:
    """The tables as plain data (caption, header, formatted cells) for the HTML report."""
    return [{"name": t.name, "reference": t.reference, "caption": t.caption, "header": t.header, "rows": t.rows} for t in tables]


def to_terminal(tables: list[Table]) -> str:
    """Plain fixed-width text of the tables (for `pacerplus report`)."""
    out = []
    for t in tables:
        widths = [max(len(h), *(len(r[i]) for r in t.rows)) if t.rows else len(h) for i, h in enumerate(t.header)]
        line = lambda cells: "  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(cells, widths)))  # noqa: E731
        out += [t.caption, line(t.header), "  ".join("-" * w for w in widths), *[line(r) for r in t.rows], ""]
    return "\n".join(out)
