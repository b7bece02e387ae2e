"""`pacerplus report RUN_DIR` prints the main table and summarises several segments."""

import shutil

from pacerplus.pipeline.cli import main
from test_evaluate_stage import SEG, evaluate, make_run


def test_report_prints_the_main_table(tmp_path, capsys):
    log, run = make_run(tmp_path)
    evaluate(log, run)
    assert main(["report", str(run)]) == 0
    out = capsys.readouterr().out
    assert "Reference: synthetic ground truth" in out and "30 Hz" in out
    line = next(ln for ln in out.splitlines() if ln.startswith("Kinematic (no physics)"))
    assert line.split()[3:6] == ["0.0", "100.0", "0.0"]  # MPJPE, G-MPJPE, PA-MPJPE
    assert "tracked" not in out.split("G-MPJPE")[1].split("\n")[0]  # split table only with --split
    assert not (run / "summary").exists()


def test_report_of_two_segments_writes_a_run_summary(tmp_path, capsys):
    log, run = make_run(tmp_path)
    evaluate(log, run)
    shutil.copytree(run / SEG, run / "seg1")
    shutil.copytree(log / "ground_truth" / SEG, log / "ground_truth" / "seg1")
    evaluate(log, run, segment="seg1")
    assert main(["report", str(run), "--format", "md", "--split"]) == 0
    out = capsys.readouterr().out
    assert "Mean over 2 pedestrian(s), 120 frames" in out
    assert "MPJPE tracked" in out
    for ext in ("md", "csv", "tex"):
        assert (run / "summary" / f"table.{ext}").stat().st_size > 0


def test_report_without_evaluation_is_one_clear_error(tmp_path, capsys):
    (tmp_path / "run").mkdir()
    assert main(["report", str(tmp_path / "run")]) == 3  # a missing artefact is bad input
    assert "evaluate/metrics.parquet" in capsys.readouterr().err
