"""The report stage shows `pacerplus animate` edits of the run's pedestrians (RUN/<segment>/animate/*/):
original and edited metrics side by side with the edit's video; a run without edits has no such section."""

from __future__ import annotations

import json

from pacerplus.core.artefacts import read_json, write_json
from pacerplus.core.catalogue import ANIMATE_COMPARE_VIDEO, ANIMATE_FOLDER, ANIMATE_SUMMARY, REPORT_EDIT_VIDEO, SEGMENT
from pacerplus.pipeline.cli import main
from test_evaluate_stage import SEG, evaluate, make_run
from test_report_stage import report

TINY = "simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n"


def test_report_shows_an_edit_side_by_side_and_no_section_without_one(tmp_path, capsys):
    log, run = make_run(tmp_path)
    write_json(SEGMENT.path(run / SEG), {"segment": SEG, "pedestrians": {"ped_a": {}}})
    evaluate(log, run)
    html = (report(log, run) / "index.html").read_text()
    assert 'id="edits"' not in html and "Edited with pacerplus animate" not in html and "original_vs_edited" not in html

    (tmp_path / "tiny.yaml").write_text(TINY)
    spec = tmp_path / "wave_edit.yaml"
    spec.write_text(f"scene: {{run: {{dir: {run}}}}}\npedestrians:\n  - from: ped_a\n    id: ped_a_waves\n"
                    "    content: [{motion: wave_right, start: 0.3, duration: 1.0, blend: 0.2}]\n")
    assert main(["animate", str(spec), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml")]) == 0
    capsys.readouterr()
    edit = run / SEG / ANIMATE_FOLDER / "wave_edit"
    entry = json.loads((edit / ANIMATE_SUMMARY).read_text())["pedestrians"][0]

    out = report(log, run)  # the report stage again: it picks the edit up
    html = (out / "index.html").read_text()
    assert html.count('id="edits"') == 1 and 'id="edit-wave_edit-ped_a_waves"' in html
    assert "Pedestrian ped_a, edited as ped_a_waves (edit wave_edit)" in html
    assert "Edited with pacerplus animate: wave_edit (as ped_a_waves)" in html  # noted in ped_a's own section
    o = entry["original"]
    assert (f"<td>Trajectory error (m)</td><td>{o['trajectory_error_m']:.3f}</td>"
            f"<td>{entry['trajectory_error_m']:.3f}</td>") in html
    c, oc = entry["content"][0], o["content"][0]
    assert (f"<td>wave_right on {c['parts']}, 0.3-1.3 s: joints&#x27; error (mm)</td><td>{oc['tracking_error_mm']:.0f}</td>"
            f"<td>{c['tracking_error_mm']:.0f}</td>") in html
    asset = REPORT_EDIT_VIDEO.name.format(edit="wave_edit", folder="ped_a_waves")
    assert f'src="{asset}"' in html and asset in read_json(out / "report.json")["assets"]
    assert (out / asset).read_bytes() == (edit / "ped_a_waves" / ANIMATE_COMPARE_VIDEO).read_bytes()
    assert f"<td>Falls</td><td>{o['falls']}</td><td>{entry['falls']}</td>" in html
    # the same inputs, the same page
    first = (out / "index.html").read_bytes()
    assert (report(log, run) / "index.html").read_bytes() == first


def test_an_unreadable_edit_is_a_note_not_a_failure(tmp_path):
    log, run = make_run(tmp_path)
    evaluate(log, run)
    bad = run / SEG / ANIMATE_FOLDER / "broken" / ANIMATE_SUMMARY
    bad.parent.mkdir(parents=True)
    bad.write_text('{"pedestrians": [{"from": "ped_a", "original": {}}]}')
    html = (report(log, run) / "index.html").read_text()
    assert 'id="edits"' in html and "Edit broken:" in html and "left out" in html
