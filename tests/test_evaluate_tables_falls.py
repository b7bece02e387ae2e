"""The evaluate stage's tables on two different pedestrians, one with a gap in its frames, on terrain
1.5 m above z = 0, with falls (pelvis too low, and declared by the simulator): every aggregated cell
of the main table against a hand computation ("mean over pedestrians", "the longest run of common
frames", "Fall frames" summed, "No fall (%)" over pedestrians)."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest

from pacerplus.core.artefacts import read_npz, read_parquet, write_npz
from pacerplus.core.config import load_config
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.motion.clip import MotionClip
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage

SEG = "seg0"
T = 60
T0 = 12.05
GROUND = 1.5  # the terrain's height: the fall rule must measure the pelvis from it
SOLE = 0.8977  # pelvis height above the ground that puts the rest pose's lowest sole point on it
GAP = range(20, 25)  # frames ped_b's full simulation lacks: its common frames are 25..59


def _glide(step: float) -> MotionClip:
    lq = np.zeros((T, 24, 4))
    lq[..., 0] = 1.0
    root = np.stack([step * np.arange(T), np.zeros(T), np.full(T, GROUND + SOLE)], axis=1)
    return MotionClip(root, lq, fps=30.0, t0=T0)


def _write_sim(path: Path, clip: MotionClip, shift: np.ndarray, frames: np.ndarray | None = None,
               fall: tuple[int, ...] = ()) -> None:
    """A sim.npz of `clip` moved by `shift` ([3] or per frame [T, 3]) on `frames` (default all)."""
    frames = np.arange(T) if frames is None else frames
    shift = np.broadcast_to(shift, (T, 3))[frames]
    joints = clip.joint_positions()[frames] + shift[:, None, :]
    flags = np.isin(frames, fall)
    write_npz(path, meta={"fps": 30.0}, qpos=qpos_from_frame(clip.root_pos[frames] + shift, clip.local_quat[frames]),
              joint_pos=joints, foot_contact=np.ones((len(frames), 4), bool), torque=np.zeros((len(frames), 69)),
              mask=np.ones((len(frames), 24), bool), fall=flags, t=clip.times[frames])


def _make_run(tmp: Path) -> tuple[Path, Path]:
    log, run = tmp / "log", tmp / "run"
    seg = run / SEG
    HeightGrid.flat((1.2, 0.0), 8.0, 0.1, z=GROUND).save(seg / "terrain" / "heightgrid.npz")
    peds = {"ped_a": (0.04, 0.1), "ped_b": (0.02, 0.3)}  # glide per frame (m), reference offset along y (m)
    for ped, (step, off) in peds.items():
        gt = _glide(step)
        gt.save(log / "ground_truth" / SEG / "pedestrians" / f"{ped}.npz")
        ref = MotionClip(gt.root_pos + [0.0, off, 0.0], gt.local_quat, fps=30.0, t0=T0)
        write_npz(seg / "pose3d" / ped / "reference.npz", meta=ref.to_meta(), root_pos=ref.root_pos,
                  local_quat=ref.local_quat, conf=np.full((T, 24), 0.9))
        write_npz(seg / "masks" / ped / "mask.npz", meta={"fps": 30.0}, mask=np.ones((T, 24), bool), t=gt.times)
    sims = seg / "simulate"
    a, b = _glide(0.04), _glide(0.02)
    _write_sim(sims / "ped_a" / "full" / "sim.npz", a, np.zeros(3))
    drop = np.zeros((T, 3))
    drop[:, 2] = -0.02
    drop[50:53, 2] = -0.52  # pelvis 0.378 m above the terrain (2.38 m above z = 0): a fall of 3 frames
    _write_sim(sims / "ped_a" / "masked" / "sim.npz", a, drop)
    kept = np.array([k for k in range(T) if k not in GAP])
    # declared falls at frames 10 (outside the common run: not counted) and 30
    _write_sim(sims / "ped_b" / "full" / "sim.npz", b, np.array([0.05, 0.0, 0.0]), frames=kept, fall=(10, 30))
    # declared falls at 22 (in the gap) and 40..44
    _write_sim(sims / "ped_b" / "masked" / "sim.npz", b, np.array([0.0, 0.0, -0.04]), fall=(22, 40, 41, 42, 43, 44))
    return log, run


@pytest.fixture(scope="module")
def evaluated(tmp_path_factory: pytest.TempPathFactory) -> Path:
    log, run = _make_run(tmp_path_factory.mktemp("tables"))
    run_stage(StageContext("evaluate", load_config(), log, run, SEG))
    return run / SEG / "evaluate"


def _main_table(md: str) -> dict[str, dict[str, str]]:
    lines = md.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("| Method |"))
    header = [c.strip() for c in lines[start].strip("|").split("|")]
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split("|")]
        rows[cells[0]] = dict(zip(header, cells))
    return rows


def test_per_pedestrian_frames_are_the_longest_common_run(evaluated: Path) -> None:
    recs = {(r["pedestrian"], r["row"], r["joints"]): r for r in read_parquet(evaluated / "metrics.parquet").to_pylist()}
    assert recs[("ped_a", "kinematic", "all")]["n_frames"] == T
    for row in ("kinematic", "interpolated", "physics_full", "physics_masked"):
        assert recs[("ped_b", row, "all")]["n_frames"] == 35  # 25..59, not the 20 frames before the gap, nor 55 in all
    curves, _ = read_npz(evaluated / "ped_b" / "curves.npz")
    np.testing.assert_allclose(curves["t"], T0 + np.arange(25, T) / 30)
    assert recs[("ped_b", "physics_full", "all")]["fall_frames"] == 1 and recs[("ped_b", "physics_full", "all")]["fell"]
    assert recs[("ped_a", "physics_masked", "all")]["fall_frames"] == 3
    assert recs[("ped_b", "physics_masked", "all")]["fall_frames"] == 5
    assert recs[("ped_a", "physics_full", "all")]["fall_frames"] == 0 and recs[("ped_a", "physics_full", "all")]["fell"] is False


# Hand computation, main table (mm, m for Traj), mean over the two pedestrians:
# G-MPJPE  kinematic (100 + 300) / 2; full (0 + 50) / 2; masked ((57 * 20 + 3 * 520) / 60 + 40) / 2
# Vel      masked: ped_a jumps 0.5 m down and back up (2 of 59 steps, every joint): (2 * 500 / 59 + 0) / 2
# Accel    masked: the drop's second differences are 0.5 m on 4 of 58 frames: (4 * 500 / 58 + 0) / 2 (Jitter alike)
# FL       masked: ped_a sunk 20 mm (520 on the 3 fall frames), ped_b 40 mm: like G-MPJPE
# FS       every foot glides with the pelvis: (40 + 20) / 2 for the kinematic and full rows
# Traj     full: ped_a 0.1 m beside its reference root, ped_b |(0.05, -0.3)|: (0.1 + 0.30414) / 2
# Falls    full: 0 + 1 frames, one pedestrian of two fell; masked: 3 (pelvis low on the raised
#          terrain) + 5 (declared 40..44; 22 lies in the gap), both fell
EXPECTED = {
    "Kinematic (no physics)": {"MPJPE": "0.0", "G-MPJPE": "200.0", "PA-MPJPE": "0.0", "Vel": "0.00", "Accel": "0.00",
                               "FS": "30.00", "FL": "0.00", "Traj (m)": "0.000", "Fall frames": "0", "No fall (%)": "100"},
    "Physics, full body (no mask)": {"MPJPE": "0.0", "G-MPJPE": "25.0", "Vel": "0.00", "FS": "30.00", "FL": "0.00",
                                     "Traj (m)": "0.202", "Fall frames": "1", "No fall (%)": "50"},
    "Physics, masked (ours)": {"MPJPE": "0.0", "G-MPJPE": "42.5", "Vel": f"{(2 * 500 / 59) / 2:.2f}",
                               "Accel": f"{(4 * 500 / 58) / 2:.2f}", "Jitter": f"{(4 * 500 / 58) / 2:.2f}", "FL": "42.50",
                               "Traj (m)": "0.200", "Fall frames": "8", "No fall (%)": "0"},
}


def test_main_table_cells_are_means_over_pedestrians(evaluated: Path) -> None:
    md = (evaluated / "table.md").read_text()
    assert "Mean over 2 pedestrian(s), 95 frames each row." in md  # 60 + 35
    table = _main_table(md)
    for row, cells in EXPECTED.items():
        for col, want in cells.items():
            assert table[row][col] == want, f"{row} / {col}: {table[row][col]} != {want}"


def test_csv_carries_the_same_aggregates_unrounded(evaluated: Path) -> None:
    rows = {(r["table"], r["row"], r["joints"]): r for r in csv.DictReader(io.StringIO((evaluated / "table.csv").read_text()))}
    full = rows[("main", "physics_full", "all")]
    assert int(full["n_pedestrians"]) == 2 and int(full["n_frames"]) == 95
    assert float(full["traj_m"]) == pytest.approx((0.1 + np.hypot(0.05, 0.3)) / 2, abs=1e-4)
    assert float(full["g_mpjpe_mm"]) == pytest.approx(25.0, abs=1e-4)
    masked = rows[("main", "physics_masked", "all")]
    assert float(masked["g_mpjpe_mm"]) == pytest.approx(((57 * 20 + 3 * 520) / 60 + 40) / 2, abs=1e-4)
    assert float(masked["vel_mm"]) == pytest.approx(500 / 59, abs=1e-4)
    assert float(masked["fall_frames"]) == 8 and float(masked["no_fall_pct"]) == 0.0
    # the split table's cells are means over pedestrians too; fall columns only on the whole body
    split = rows[("split", "kinematic", "tracked")]
    assert float(split["g_mpjpe_mm"]) == pytest.approx(200.0, abs=1e-4) and split["fall_frames"] == ""
