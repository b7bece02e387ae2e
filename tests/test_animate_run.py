"""`pacerplus animate` on a run: the edited pedestrians go beside the run's files (never over them), with
the original and the edited side by side (report.md, animate.json `original`, original_vs_edited.mp4)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from pacerplus.animate.runner import COMPARE_VIDEO, REPORT, SUMMARY
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import write_json
from pacerplus.core.catalogue import REFERENCE, SEGMENT, SIM
from pacerplus.core.config import load_config
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.track import simulate_and_score
from pacerplus.stages.report.settings import ReportSettings

TINY = {"simulate": {"controller": "pd", "search": {"beam": 2, "samples": 3, "lookahead_steps": 3}}}


def _digest(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A one-pedestrian run: segment.json, the pose3d reference (a 1.5 s walk) and its `full` simulation."""
    run = tmp_path_factory.mktemp("run")
    seg = run / "seg"
    write_json(SEGMENT.path(seg), {"segment": "seg", "pedestrians": {"ped_0": {}}})
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (6.0, 0.0)], speed=1.2, duration=1.5, seed=0))
    REFERENCE.path(seg, "ped_0").parent.mkdir(parents=True)
    clip.save(REFERENCE.path(seg, "ped_0"))
    SIM.path(seg, "ped_0", variant="full").parent.mkdir(parents=True)
    simulate_and_score(clip, np.ones((clip.num_frames, 24), bool), "full", load_config(None, TINY), None, "ped_0",
                       SIM.path(seg, "ped_0", variant="full"))
    return run


def _spec(tmp: Path, run: Path) -> Path:
    spec = tmp / "wave_edit.yaml"
    spec.write_text(f"scene: {{run: {{dir: {run}, variant: full}}}}\npedestrians:\n  - from: ped_0\n    id: ped_0_waves\n"
                    "    content: [{motion: wave_right, start: 0.3, duration: 1.0, blend: 0.2}]\n")
    (tmp / "tiny.yaml").write_text("simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n")
    return spec


def test_edits_go_beside_the_run_and_never_over_it(run_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = _spec(tmp_path, run_dir)
    before = _digest(run_dir)
    args = ["animate", str(spec), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml")]
    assert main(args) == 0
    out = run_dir / "seg" / "animate" / "wave_edit"
    after = _digest(run_dir)
    assert {k: v for k, v in after.items() if not k.startswith("seg/animate/")} == before  # originals untouched
    assert (out / "ped_0_waves" / "sim.npz").is_file()
    m = json.loads((out / SUMMARY).read_text())["pedestrians"][0]
    o = m["original"]
    assert o["sim"] == str(SIM.path(run_dir / "seg", "ped_0", variant="full")) and o["falls"] == 0
    # the original never waved: its arm is far from the new content, the edited one close to it
    assert o["content"][0]["tracking_error_mm"] > 2 * m["content"][0]["tracking_error_mm"]
    report = (out / REPORT).read_text()
    assert "| ped_0 | ped_0_waves | 0 / " in report and COMPARE_VIDEO in report
    video = imageio.get_reader(out / "ped_0_waves" / COMPARE_VIDEO)
    panel = ReportSettings()
    assert video.get_data(0).shape == (panel.panel_height, 2 * panel.panel_width, 3) and video.count_frames() == 46
    video.close()
    capsys.readouterr()
    # a second time: refused, one line, nothing changed
    assert main(args) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "exists; animate never overwrites a run's files" in err[0]
    assert _digest(run_dir) == after


def test_out_is_needed_without_a_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    spec = tmp_path / "s.yaml"
    spec.write_text("scene: {flat: true}\npedestrians:\n  - path: [[0, 0], [3, 0]]\n    duration: 1\n")
    assert main(["animate", str(spec), "--controller", "pd"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out DIR is needed unless the scene is a run's segment" in err[0]


def test_a_run_pedestrian_keeps_its_mask_and_tracks_the_content(run_dir: Path, tmp_path: Path) -> None:
    """With a masks-stage mask hiding the right arm, the edit tracks it inside the window only."""
    from pacerplus.core.artefacts import write_npz
    from pacerplus.core.catalogue import MASK

    run = tmp_path / "run"
    import shutil

    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("animate"))
    arm = SKELETON.indices(["R_Shoulder", "R_Elbow", "R_Wrist"])
    mask = np.ones((46, 24), bool)
    mask[:, arm] = False
    MASK.path(run / "seg", "ped_0").parent.mkdir(parents=True)
    write_npz(MASK.path(run / "seg", "ped_0"), meta={}, mask=mask, t=np.arange(46) / 30.0)
    spec = _spec(tmp_path, run)
    out = tmp_path / "out"
    assert main(["animate", str(spec), "--out", str(out), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml"),
                 "--no-video"]) == 0
    with np.load(out / "ped_0_waves" / "sim.npz") as z:
        used = z["mask"]
    t = np.arange(46) / 30.0
    inside = (t >= 0.3 - 1e-9) & (t < 1.3 - 1e-9)
    assert used[np.ix_(inside, arm)].all() and not used[np.ix_(~inside, arm)].any()
