"""`pacerplus results`: docs/results.md from a run folder the test makes (evaluate on test_evaluate_stage's run)."""

from __future__ import annotations

from pacerplus.core.artefacts import read_json
from pacerplus.core.config import load_config
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.registry import run_stage
from test_evaluate_stage import SEG, make_run


def test_results_page_holds_the_run_s_tables_provenance_and_the_benchmark(tmp_path, capsys) -> None:
    log, run = make_run(tmp_path)
    run_stage(StageContext("evaluate", load_config(None), log, run, SEG))
    bench = tmp_path / "bench.md"
    bench.write_text("| case | falls |\n|---|---|\n| straight | 0 |\n")
    out = tmp_path / "results.md"
    assert main(["results", str(run), "--bench", str(bench), "--out", str(out)]) == 0
    text = out.read_text()
    prov = read_json(run / SEG / "evaluate" / "evaluate.json")
    assert f"run `{run.name}`" in text and prov["config_hash"] in text and prov["software_version"] in text
    table = (run / SEG / "evaluate" / "table.md").read_text()
    body = table.split("\n", 1)[1].rstrip("\n")  # the table.md under its demoted title
    assert f"### {table.splitlines()[0].lstrip('# ')}" in text and body in text
    assert "## Physics benchmark" in text and "| straight | 0 |" in text
    assert main(["results", str(tmp_path / "nothing"), "--out", str(out)]) == 3  # no run folder: bad input
