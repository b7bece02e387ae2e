"""The report page: plain HTML + inline CSS, pictures embedded as data URIs, no script, no network."""

from __future__ import annotations

import base64
from dataclasses import dataclass, field
from html import escape
from typing import Any

CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",sans-serif;margin:24px;color:#222;max-width:1400px}
h1{font-size:22px}h2{font-size:18px;border-bottom:1px solid #ccc;padding-bottom:4px;margin-top:32px}h3{font-size:15px}
table.metrics{border-collapse:collapse;margin:8px 0 20px;font-size:13px}
table.metrics caption{caption-side:top;text-align:left;font-size:12px;color:#444;padding-bottom:6px;max-width:1100px}
table.metrics th,table.metrics td{padding:3px 8px;border-bottom:1px solid #ddd;text-align:right;white-space:nowrap}
table.metrics th:first-child,table.metrics td:first-child{text-align:left}
table.metrics thead th{border-bottom:2px solid #444}
img.plot{max-width:100%;display:block;margin:6px 0}
.thumbs img{height:140px;margin:2px;border:1px solid #ccc}
.meta{font-size:12px;color:#555}
video{max-width:100%;background:#111}
"""


def data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def table_html(table: dict[str, Any]) -> str:
    head = "".join(f"<th>{escape(h)}</th>" for h in table["header"])
    body = "".join("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in row) + "</tr>" for row in table["rows"])
    return (
        f'<table class="metrics" data-table="{escape(table["name"])}" data-reference="{escape(table["reference"])}">'
        f"<caption>{escape(table['caption'])}</caption><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    )


@dataclass
class PedestrianSection:
    pedestrian: str
    summary: str  # one line: reference, frames, missing rows
    images: list[tuple[str, bytes]] = field(default_factory=list)  # (caption, png)
    thumbnails: list[bytes] = field(default_factory=list)
    video: str | None = None  # path relative to index.html
    notes: list[str] = field(default_factory=list)
    tables: list[dict[str, Any]] = field(default_factory=list)  # per-pedestrian breakdown (table_html's format)


@dataclass
class EditSection:
    """One edited pedestrian of a `pacerplus animate` edit: original | edited metrics and video."""

    anchor: str  # the section's id
    title: str
    table: dict[str, Any]  # table_html's format
    video: str | None  # path relative to index.html
    notes: list[str] = field(default_factory=list)


def edits_html(edits: list[EditSection], notes: list[str]) -> list[str]:
    parts = ['<h2 id="edits">Edits (pacerplus animate)</h2>',
             '<p class="meta">Pedestrians of this run edited with <code>pacerplus animate</code> (RUN/&lt;segment&gt;/animate/): '
             "the run's simulation (original) and the edited one, side by side.</p>"]
    parts += [f'<p class="meta">{escape(n)}</p>' for n in notes]
    for e in edits:
        parts.append(f'<section id="{escape(e.anchor)}"><h3>{escape(e.title)}</h3>')
        parts += [f'<p class="meta">{escape(n)}</p>' for n in e.notes]
        parts.append(table_html(e.table))
        if e.video:
            parts.append(f'<video controls loop muted preload="metadata" width="720" src="{escape(e.video)}"></video>'
                         '<p class="meta">original (the run\'s simulation) | edited</p>')
        parts.append("</section>")
    return parts


def page(
    title: str,
    meta_line: str,
    tables: list[dict[str, Any]],
    terrain_png: bytes | None,
    peds: list[PedestrianSection],
    downloads: list[str] | None = None,
    notes: list[str] | None = None,
    edits: list[EditSection] | None = None,
    edit_notes: list[str] | None = None,
) -> str:
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        f"<title>{escape(title)}</title>",
        # a blank favicon, so a browser opening the file asks for nothing else
        '<link rel="icon" href="data:,">',
        f"<style>{CSS}</style></head><body>",
        f"<h1>{escape(title)}</h1>",
        f'<p class="meta">{escape(meta_line)}</p>',
        '<h2 id="tables">Tables</h2>',
    ]
    parts += [table_html(t) for t in tables] or ([] if notes else ["<p>No table: no pedestrian could be scored.</p>"])
    parts += [f"<p>{escape(n)}</p>" for n in notes or []]
    if downloads:
        links = ", ".join(f'<a href="{escape(d)}">{escape(d)}</a>' for d in downloads)
        parts.append(f'<p class="meta">The same tables as files: {links}.</p>')
    if terrain_png is not None:
        parts += ['<h2 id="terrain">Terrain</h2>', f'<img class="plot" alt="terrain height map with trajectories" src="{data_uri(terrain_png)}">']
    parts.append('<h2 id="pedestrians">Pedestrians</h2>')
    for sec in peds:
        parts.append(f'<section id="ped-{escape(sec.pedestrian)}"><h3>Pedestrian {escape(sec.pedestrian)}</h3>')
        parts.append(f'<p class="meta">{escape(sec.summary)}</p>')
        parts += [f"<p class=\"meta\">{escape(n)}</p>" for n in sec.notes]
        parts += [table_html(t) for t in sec.tables]
        if sec.video:
            parts.append(
                f'<video controls loop muted preload="metadata" width="720" src="{escape(sec.video)}"></video>'
                '<p class="meta">camera crop | reference (kinematic) | simulation (physics, masked)</p>'
            )
        for caption, png in sec.images:
            parts.append(f'<img class="plot" alt="{escape(caption)}" src="{data_uri(png)}">')
        if sec.thumbnails:
            parts.append('<div class="thumbs">' + "".join(
                f'<img alt="keypoint overlay" src="{data_uri(p)}">' for p in sec.thumbnails) + "</div>")
        parts.append("</section>")
    if edits or edit_notes:
        parts += edits_html(edits or [], edit_notes or [])
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"
