"""The evaluate stage on a small run the test writes: rows, references, tables, determinism."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest

from pacerplus.core.artefacts import read_json, read_npz, read_parquet, write_npz, write_parquet
from pacerplus.core.config import load_config
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import qpos_from_frame
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.stage import StageContext
from pacerplus.pipeline.registry import run_stage
from pacerplus.stages.evaluate.baselines import interpolate_masked

SEG = "seg0"
T = 60
T0 = 12.05  # the segment's time base need not sit on the 1/30 s grid
STEP = 0.04  # m per frame: 1.2 m/s
SOLE = 0.8977  # pelvis height that puts the rest pose's lowest sole point (right foot) on z = 0
LEFT_ARM = SKELETON.indices(["L_Thorax", "L_Shoulder", "L_Elbow", "L_Wrist", "L_Hand"])


def gt_clip() -> MotionClip:
    """Rest pose gliding along x at 4 cm/frame, soles on the ground."""
    lq = np.zeros((T, 24, 4))
    lq[..., 0] = 1.0
    root = np.stack([STEP * np.arange(T), np.zeros(T), np.full(T, SOLE)], axis=1)
    return MotionClip(root, lq, fps=30.0, t0=T0)


def write_sim(path: Path, clip: MotionClip, shift: np.ndarray, fall: np.ndarray | None = None) -> None:
    """A sim.npz that follows `clip` moved by `shift` (m)."""
    t = clip.times
    n = len(t)
    joints = clip.joint_positions() + shift
    write_npz(
        path,
        meta={"fps": 30.0},
        qpos=qpos_from_frame(clip.root_pos + shift, clip.local_quat),
        joint_pos=joints,
        foot_contact=np.ones((n, 4), bool),
        torque=np.zeros((n, 69)),
        mask=np.ones((n, 24), bool),
        fall=np.zeros(n, bool) if fall is None else fall,
        t=t,
    )


def make_run(tmp: Path, with_gt: bool = True, peds: tuple[str, ...] = ("ped_a",)) -> tuple[Path, Path]:
    """LOG and RUN folders: per pedestrian a reference 10 cm (along y) off the ground truth, its
    left arm masked on frames 20-39, sims `full` = ground truth and `masked` = 2 cm sunk."""
    log, run = tmp / "log", tmp / "run"
    seg = run / SEG
    HeightGrid.flat((1.2, 0.0), 8.0, 0.1).save(seg / "terrain" / "heightgrid.npz")
    gt = gt_clip()
    t = gt.times
    for ped in peds:
        if with_gt:
            gt.save(log / "ground_truth" / SEG / "pedestrians" / f"{ped}.npz")
        ref_clip = MotionClip(gt.root_pos + np.array([0.0, 0.1, 0.0]), gt.local_quat, fps=30.0, t0=T0)
        conf = np.full((T, 24), 0.9)
        conf[20:40][:, LEFT_ARM] = 0.1
        write_npz(
            seg / "pose3d" / ped / "reference.npz",
            meta=ref_clip.to_meta(),
            root_pos=ref_clip.root_pos,
            local_quat=ref_clip.local_quat,
            conf=conf,
        )
        mask = conf > 0.5
        write_npz(seg / "masks" / ped / "mask.npz", meta={"fps": 30.0}, mask=mask, t=t)
        write_sim(seg / "simulate" / ped / "full" / "sim.npz", gt, np.zeros(3))
        write_sim(seg / "simulate" / ped / "masked" / "sim.npz", gt, np.array([0.0, 0.0, -0.02]))
    return log, run


def evaluate(log: Path, run: Path, overrides: dict | None = None, segment: str = SEG) -> Path:
    config = load_config(None, overrides)
    run_stage(StageContext("evaluate", config, log, run, segment))
    return run / segment / "evaluate"


def records(out: Path) -> dict[tuple[str, str, str], dict]:
    rows = read_parquet(out / "metrics.parquet").to_pylist()
    return {(r["pedestrian"], r["row"], r["joints"]): r for r in rows}


def test_rows_against_ground_truth_have_known_values(tmp_path):
    log, run = make_run(tmp_path)
    out = evaluate(log, run)
    rec = records(out)
    assert len(rec) == 4 * 3
    kin = rec[("ped_a", "kinematic", "all")]
    assert kin["reference"] == "ground_truth"
    assert kin["n_frames"] == T
    assert kin["g_mpjpe_mm"] == pytest.approx(100.0)
    assert kin["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert kin["pa_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert kin["traj_m"] == pytest.approx(0.0, abs=1e-9)  # the reference is the target
    full = rec[("ped_a", "physics_full", "all")]
    assert full["g_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)
    assert full["traj_m"] == pytest.approx(0.1)  # the target was the 10 cm-off reference
    # the glide is foot sliding: 4 cm/frame on every foot point, every frame in contact
    assert full["fs_mm"] == pytest.approx(40.0, abs=1e-3)
    # ... in one contact run per foot over the whole clip: its first step is the touchdown, its last the lift-off
    assert full["fs_touchdown_mm"] == pytest.approx(40.0 / (T - 1), abs=1e-3)
    assert full["fs_lift_off_mm"] == pytest.approx(40.0 / (T - 1), abs=1e-3)
    assert full["fs_touchdown_mm"] + full["fs_stance_mm"] + full["fs_lift_off_mm"] == pytest.approx(full["fs_mm"])
    assert full["fl_mm"] == pytest.approx(0.0, abs=1e-3)
    assert full["flight_share"] == 0.0 and np.isnan(full["contact_frames"])  # down throughout: no stance ends inside the clip
    masked = rec[("ped_a", "physics_masked", "all")]
    assert masked["g_mpjpe_mm"] == pytest.approx(20.0)
    assert masked["fl_mm"] == pytest.approx(20.0, abs=1e-3)  # sunk 2 cm
    assert masked["float_mm"] == pytest.approx(0.0, abs=1e-6)
    assert full["fall_frames"] == 0 and full["fell"] is False
    # tracked vs infilled split
    assert rec[("ped_a", "kinematic", "tracked")]["n_joint_frames"] == T * 24 - 20 * len(LEFT_ARM)
    assert rec[("ped_a", "kinematic", "infilled")]["n_joint_frames"] == 20 * len(LEFT_ARM)
    assert rec[("ped_a", "kinematic", "tracked")]["fell"] is None
    assert np.isnan(rec[("ped_a", "kinematic", "tracked")]["fs_stance_mm"])  # whole-body columns only on `all`


def test_tables_in_three_formats_state_reference_joints_and_rate(tmp_path):
    log, run = make_run(tmp_path)
    out = evaluate(log, run)
    md = (out / "table.md").read_text()
    assert "Reference: synthetic ground truth" in md and "30 Hz" in md and "all 24 joints" in md
    assert md.count("| Physics, masked (ours) |") == 2  # main + split table
    assert "| Kinematic (no physics) | 0.0 | 100.0 |" in md
    tex = (out / "table.tex").read_text()
    assert "\\toprule" in tex and "\\bottomrule" in tex and tex.count("\\begin{tabular}") == 2
    csv_lines = (out / "table.csv").read_text().splitlines()
    assert csv_lines[0].startswith("table,reference,reference_joints,fps,row,joints")
    assert len(csv_lines) == 1 + 4 + 8  # header, main rows, split rows (4 rows x 2 sets)
    summary = read_json(out / "evaluate.json")
    assert summary["rows"] == ["kinematic", "interpolated", "physics_full", "physics_masked"]
    assert summary["pedestrians"]["ped_a"]["reference"] == "ground_truth"
    curves, _ = read_npz(out / "ped_a" / "curves.npz")
    assert curves["t"].shape == (T,)
    assert np.allclose(curves["kinematic_g_mpjpe"], 0.1)


def test_interpolated_row_recovers_a_wrong_masked_arm(tmp_path):
    log, run = make_run(tmp_path)
    ref_path = run / SEG / "pose3d" / "ped_a" / "reference.npz"
    arrays, meta = read_npz(ref_path)
    lq = arrays["local_quat"].copy()
    # while masked, the left shoulder swings the arm down by 90 degrees (about x)
    lq[20:40, SKELETON.index("L_Shoulder")] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]
    write_npz(ref_path, meta=meta, root_pos=arrays["root_pos"], local_quat=lq, conf=arrays["conf"])
    rec = records(evaluate(log, run))
    kin_inf = rec[("ped_a", "kinematic", "infilled")]
    interp_inf = rec[("ped_a", "interpolated", "infilled")]
    assert kin_inf["mpjpe_mm"] > 100.0
    assert interp_inf["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)  # rigid glide: interpolation is exact
    assert interp_inf["g_mpjpe_mm"] == pytest.approx(100.0)
    # tracked joints are untouched by the infill
    assert rec[("ped_a", "interpolated", "tracked")]["g_mpjpe_mm"] == pytest.approx(100.0)


def test_interpolate_masked_is_linear_between_trusted_frames():
    joints = np.zeros((5, 24, 3))
    joints[:, 3, 0] = [0.0, 9.0, 9.0, 9.0, 4.0]  # frames 1-3 untrusted
    mask = np.ones((5, 24), bool)
    mask[1:4, 3] = False
    out = interpolate_masked(joints, mask)
    assert np.allclose(out[:, 3, 0], [0.0, 1.0, 2.0, 3.0, 4.0])
    assert np.allclose(out[:, 4], 0.0)


def test_without_ground_truth_uses_the_tracked_reference(tmp_path):
    log, run = make_run(tmp_path, with_gt=False)
    out = evaluate(log, run)
    rec = records(out)
    kin = rec[("ped_a", "kinematic", "all")]
    assert kin["reference"] == "tracked"
    assert kin["g_mpjpe_mm"] == pytest.approx(0.0)
    assert rec[("ped_a", "physics_full", "all")]["g_mpjpe_mm"] == pytest.approx(100.0)
    assert np.isnan(rec[("ped_a", "physics_full", "infilled")]["g_mpjpe_mm"])  # no reference there
    assert "Reference: the tracked pose3d reference" in (out / "table.md").read_text()


def test_lidar_hkp_reference_on_labelled_frames_only(tmp_path):
    log, run = make_run(tmp_path, with_gt=False)
    t = gt_clip().times
    truth = gt_clip().joint_positions()
    hkp_types = {5: "L_Shoulder", 8: "L_Hip", 16: "R_Hip", 10: "L_Ankle", 20: "Head"}
    names = ("t", "laser_object_id", "type", "x", "y", "z")
    cols: dict[str, list] = {c: [] for c in names}
    for k in range(0, T, 3):  # the log's 10 Hz frames
        for ped in ("ped_a", "other"):
            for kp, name in hkp_types.items():
                p = truth[k, SKELETON.index(name)]
                for c, v in zip(names, (t[k], ped, kp, *p)):
                    cols[c].append(v)
    cols["type"] = pa.array(cols["type"], pa.int8())
    write_parquet(run / SEG / "ingest" / "hkp_lidar.parquet", pa.table(cols))
    rec = records(evaluate(log, run))
    kin = rec[("ped_a", "kinematic", "all")]
    assert kin["reference"] == "lidar_hkp"
    assert kin["n_joint_frames"] == 20 * 5
    assert kin["g_mpjpe_mm"] == pytest.approx(100.0)
    assert kin["mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)  # root = mid-hips on both sides
    assert np.isnan(kin["vel_mm"])  # 10 Hz labels: no two consecutive 30 Hz frames
    assert "L_Shoulder" in kin["reference_joints"] and "Pelvis" not in kin["reference_joints"]


def test_missing_simulation_leaves_the_row_out_of_the_tables(tmp_path):
    log, run = make_run(tmp_path, peds=("ped_a", "ped_b"))
    sim = run / SEG / "simulate" / "ped_b" / "full" / "sim.npz"
    sim.unlink()
    out = evaluate(log, run)
    summary = read_json(out / "evaluate.json")
    assert summary["rows_left_out"] == ["physics_full"]
    assert "physics_full" in summary["pedestrians"]["ped_b"]["missing_rows"]
    table = (out / "table.md").read_text()
    assert "| Physics, full body (no mask) |" not in table
    assert "- Physics, full body (no mask) (`physics_full`): ped_b: no simulate/<ped>/full/sim.npz\n" in table  # and why
    assert ("ped_a", "physics_full", "all") in records(out)  # still in the per-pedestrian parquet


def test_artefacts_are_byte_identical_on_rerun(tmp_path):
    log, run = make_run(tmp_path)
    out = evaluate(log, run)
    first = {p.name: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    evaluate(log, run)
    second = {p.name: p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}
    assert first == second


def test_bad_mask_names_the_file(tmp_path):
    from pacerplus.core.errors import InputError

    log, run = make_run(tmp_path)
    bad = run / SEG / "masks" / "ped_a" / "mask.npz"
    write_npz(bad, mask=np.ones((T, 5), bool), t=gt_clip().times)
    with pytest.raises(InputError, match="mask.npz"):
        evaluate(log, run)


def test_only_the_pedestrians_ingest_lists_are_scored(tmp_path):
    from pacerplus.core.artefacts import write_json

    log, run = make_run(tmp_path, peds=("ped_a", "ped_b"))
    write_json(run / SEG / "ingest" / "segment.json", {"pedestrians": ["ped_b"]})
    out = evaluate(log, run)
    assert {k[0] for k in records(out)} == {"ped_b"}


def test_ground_truth_is_moved_into_the_run_frame_by_the_origin_shift(tmp_path):
    from pacerplus.core.artefacts import write_json

    log, run = make_run(tmp_path)
    shift = np.array([100.0, -50.0, 2.0])
    gt = gt_clip()
    MotionClip(gt.root_pos + shift, gt.local_quat, fps=30.0, t0=T0).save(log / "ground_truth" / SEG / "pedestrians" / "ped_a.npz")
    write_json(run / SEG / "ingest" / "segment.json", {"pedestrians": ["ped_a"], "origin_shift": shift.tolist()})
    rec = records(evaluate(log, run))
    assert rec[("ped_a", "kinematic", "all")]["g_mpjpe_mm"] == pytest.approx(100.0)
    assert rec[("ped_a", "physics_full", "all")]["g_mpjpe_mm"] == pytest.approx(0.0, abs=1e-6)


def test_a_reference_on_another_time_base_is_one_clear_error(tmp_path):
    from pacerplus.core.errors import InputError

    log, run = make_run(tmp_path)
    gt = gt_clip()
    MotionClip(gt.root_pos, gt.local_quat, fps=30.0, t0=0.0).save(log / "ground_truth" / SEG / "pedestrians" / "ped_a.npz")
    with pytest.raises(InputError, match="shares no 30 Hz frame"):
        evaluate(log, run)


def test_forcing_a_reference_the_log_lacks_is_an_error(tmp_path):
    from pacerplus.core.errors import InputError

    log, run = make_run(tmp_path, with_gt=False)
    with pytest.raises(InputError, match="no ground_truth reference"):
        evaluate(log, run, {"evaluate": {"reference": "ground_truth"}})
    rec = records(evaluate(log, run, {"evaluate": {"reference": "tracked"}}))
    assert rec[("ped_a", "kinematic", "all")]["reference"] == "tracked"


def test_config_sections_are_validated():
    from pacerplus.core.errors import ConfigError

    with pytest.raises(ConfigError, match="evaluate.reference"):
        load_config(None, {"evaluate": {"reference": "oracle"}})
    with pytest.raises(ConfigError, match="report.panel_width"):
        load_config(None, {"report": {"panel_width": 65}})  # odd: H.264 yuv420p needs even sizes
