"""The run's animate edits on the report page: `pacerplus animate SPEC` on a run writes
RUN/<segment>/animate/<spec name>/ (its animate.json and, per edited run pedestrian,
<folder>/original_vs_edited.mp4); the report shows each edited pedestrian's original and edited
metrics side by side with that video, copied beside the page. docs/stages/report.md.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pacerplus.core.artefacts import read_json
from pacerplus.core.catalogue import ANIMATE_COMPARE_VIDEO, ANIMATE_FOLDER, ANIMATE_SUMMARY, REPORT_EDIT_VIDEO
from pacerplus.core.errors import InputError


@dataclass
class EditedPedestrian:
    """One run pedestrian of one edit: what animate.json says of its original and edited simulations."""

    edit: str  # the edit's folder (the spec's name)
    spec: str  # the spec file that was run
    controller: str
    entry: dict[str, Any]  # animate.json's pedestrian entry (with `original`)
    video: bytes | None  # the edit's original_vs_edited.mp4 (None: written without video)

    @property
    def pedestrian(self) -> str:
        return str(self.entry["from"])

    @property
    def asset(self) -> str:
        """The copied video's path relative to the report folder."""
        return REPORT_EDIT_VIDEO.name.format(edit=self.edit, folder=self.entry["folder"])  # both already path components


def read_edits(seg_dir: Path) -> tuple[list[EditedPedestrian], list[str]]:
    """Every edited run pedestrian under RUN/<segment>/animate/*/ (sorted by edit, then pedestrian), and a
    note per edit that could not be read (the page says so; the report does not fail for it)."""
    found: list[EditedPedestrian] = []
    notes: list[str] = []
    for summary_path in sorted((seg_dir / ANIMATE_FOLDER).glob(f"*/{ANIMATE_SUMMARY}")):
        folder = summary_path.parent
        try:
            summary = read_json(summary_path)
            for entry in summary["pedestrians"]:
                if entry.get("original") is None:
                    continue
                video = folder / entry["folder"] / ANIMATE_COMPARE_VIDEO
                found.append(EditedPedestrian(folder.name, str(summary.get("spec", "")), str(summary.get("controller", "")),
                                              entry, video.read_bytes() if video.is_file() else None))
        except (InputError, KeyError, TypeError, ValueError) as exc:
            notes.append(f"Edit {folder.name}: {summary_path} not readable as animate's summary ({exc}); left out.")
    return found, notes


def _mm(item: dict[str, Any] | None) -> str:
    v = None if item is None else item.get("tracking_error_mm")
    return "n/a" if v is None else f"{v:.0f}"


def edit_table(e: EditedPedestrian) -> dict[str, Any]:
    """Original | edited per metric, in the page's table format (html.table_html)."""
    o, m = e.entry["original"], e.entry
    rows = [["Falls", str(o["falls"]), str(m["falls"])],
            ["Trajectory error (m)", f"{o['trajectory_error_m']:.3f}", f"{m['trajectory_error_m']:.3f}"]]
    for k, c in enumerate(m["content"]):
        oc = o["content"][k] if k < len(o["content"]) else None
        rows.append([f"{c['motion']} on {c['parts']}, {c['start']:g}-{c['end']:g} s: joints' error (mm)", _mm(oc), _mm(c)])
    return {
        "name": "edit",
        "reference": "edited reference",
        "caption": (f"Edit {e.edit} ({e.spec}, controller {e.controller}): pedestrian {e.pedestrian} edited as {m['id']}. "
                    f"Original = this run's simulate/{e.pedestrian}/{o['variant']} simulation, edited = the edit's; both "
                    "against the edited reference (trajectory: mean horizontal pelvis distance; content joints: "
                    "Pelvis-relative error in the item's window, a measure of how far the original is from the new content)."),
        "header": ["Metric", "Original", "Edited"],
        "rows": rows,
    }
