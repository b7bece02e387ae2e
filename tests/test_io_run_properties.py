"""Whole-pipeline properties in the default suite, on a tiny log (1 pedestrian, 6 frames) through
`pacerplus run --until evaluate` with a cheap search: evaluate scores the real simulate output, two
fresh runs write byte-identical files (nothing taken out), and changing one config section reruns
the stages that read it and those downstream of them, nothing else (Snakemake params = the
section's hash, pacerplus/workflow/rules/stages.smk). The config file keeps its path: a run given another
--config path reruns everything (the path is part of every job's command)."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from pacerplus.core.artefacts import read_npz, read_parquet
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.io.waymo.testing import write_test_log
from run_artefacts import artefact_paths

SEG = "seg_p"
CHEAP = {"simulate": {"search": {"beam": 1, "samples": 2, "lookahead_steps": 1}, "fallback": []}}
STAGES = {"ingest", "ingest_pedestrian", "terrain", "keypoints", "pose3d", "masks", "simulate", "evaluate"}


def _run(log: Path, out: Path, config: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, MUJOCO_GL="osmesa")
    proc = subprocess.run([sys.executable, "-m", "pacerplus", "run", str(log), "--out", str(out), "--until", "evaluate",
                           "--cores", "2", "--config", str(config)], capture_output=True, text=True, timeout=600, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _started(proc: subprocess.CompletedProcess) -> set[str]:
    return set(re.findall(r"started (\w+)", proc.stderr))


@pytest.fixture(scope="module")
def first_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, Path]:
    root = tmp_path_factory.mktemp("props")
    write_test_log(root / "log", segment=SEG, n_frames=6, n_pedestrians=1, seed=3)
    config = root / "config.yaml"
    config.write_text(yaml.safe_dump(CHEAP))
    proc = _run(root / "log", root / "run", config)
    assert _started(proc) == STAGES
    return root / "log", root / "run", config


def test_evaluate_scores_the_real_simulation_with_its_falls(first_run: tuple[Path, Path, Path]) -> None:
    _, run, _ = first_run
    seg = run / SEG
    rows = {r["row"]: r for r in read_parquet(seg / "evaluate" / "metrics.parquet").to_pylist() if r["joints"] == "all"}
    assert set(rows) == {"kinematic", "interpolated", "physics_full", "physics_masked"}
    grid = HeightGrid.load(seg / "terrain" / "heightgrid.npz")
    for variant in ("full", "masked"):
        row = rows[f"physics_{variant}"]
        assert row["reference"] == "lidar_hkp" and np.isfinite(row["g_mpjpe_mm"]) and np.isfinite(row["fs_mm"])
        sim, meta = read_npz(seg / "simulate" / "ped_00" / variant / "sim.npz")
        assert meta["external_force"] == 0.0
        assert row["n_frames"] == len(sim["t"])  # every simulated frame scored
        pelvis = sim["joint_pos"][:, 0]
        fallen = sim["fall"] | (pelvis[:, 2] - grid.height_at(pelvis[:, :2]) < 0.5)
        assert row["fall_frames"] == int(fallen.sum()) and row["fell"] == bool(fallen.any())


def test_two_fresh_runs_are_byte_identical(first_run: tuple[Path, Path, Path], tmp_path: Path) -> None:
    log, run, config = first_run
    _run(log, tmp_path / "again", config)
    files = [p.relative_to(run) for p in artefact_paths(run)]
    assert {str(f) for f in files} >= {f"{SEG}/simulate/ped_00/masked/sim.npz", f"{SEG}/masks/ped_00/mask.png",
                                       f"{SEG}/terrain/heightgrid.npz", f"{SEG}/ingest/tracks.parquet"}
    assert [p.relative_to(tmp_path / "again") for p in artefact_paths(tmp_path / "again")] == files
    for f in files:  # every byte, provenance and config hash included
        assert (run / f).read_bytes() == (tmp_path / "again" / f).read_bytes(), f


def test_a_changed_section_reruns_its_readers_and_what_follows_them(first_run: tuple[Path, Path, Path]) -> None:
    log, run, config = first_run
    mtimes = {p: p.stat().st_mtime_ns for p in artefact_paths(run)}

    current = {k: dict(v) for k, v in CHEAP.items()}

    def rerun_with(section: str, value: dict) -> set[str]:
        current[section] = {**current.get(section, {}), **value}  # one section changes, the rest stays
        config.write_text(yaml.safe_dump(current))
        return _started(_run(log, run, config))

    assert rerun_with("report", {"panel_width": 96}) == set()  # no stage up to evaluate reads `report`
    assert {p: p.stat().st_mtime_ns for p in artefact_paths(run)} == mtimes
    assert rerun_with("evaluate", {"fall_height": 0.45}) == {"evaluate"}
    changed = {p for p in artefact_paths(run) if p.stat().st_mtime_ns != mtimes.get(p)}
    assert changed and all(p.relative_to(run).parts[1] == "evaluate" for p in changed)
    assert rerun_with("simulate", {"search": {"beam": 1, "samples": 3, "lookahead_steps": 1}}) == {"simulate", "evaluate"}
    assert rerun_with("masks", {"min_run_frames": 4}) == {"masks", "simulate", "evaluate"}  # each reads the one before
