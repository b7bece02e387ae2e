"""`pacerplus track MOTION --out DIR`: outputs, their readers, the metrics line, mask specs, refusals."""

from __future__ import annotations

import json
from pathlib import Path

import imageio.v2 as imageio
import numpy as np
import pytest

from pacerplus.body.skeleton import SKELETON, body_parts
from pacerplus.core.artefacts import read_npz
from pacerplus.core.catalogue import SIM, TRACK_BVH, TRACK_METRICS, TRACK_SIM, TRACK_VIDEO, read_sim_motion
from pacerplus.core.config import validate
from pacerplus.core.errors import UsageError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.paths import MOTIONS_DIR
from pacerplus.motion.amass import write_amass
from pacerplus.motion.bvh import bvh_text, load_bvh, write_bvh
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.track import grounded, parse_mask_spec, read_motion, retarget_line, retarget_report
from pacerplus.stages.report.settings import ReportSettings

TINY = "simulate:\n  search: {beam: 2, samples: 3, lookahead_steps: 3}\n"  # as tests/test_simulate.py shrinks the search
SIM_ARRAYS = ("qpos", "joint_pos", "foot_contact", "torque", "mask", "fall", "t", "ctrl", "reset_state")  # docs/INTERFACES.md
LINE = ("MPJPE", "G-MPJPE", "FS", "FL", "accel", "falls", "CPU s per simulated s")


def _walk(tmp: Path, seconds: float = 1.5) -> Path:
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (6.0, 0.0)], speed=1.3, duration=seconds, seed=0))
    return write_bvh(clip, tmp / "walk.bvh")


@pytest.fixture(scope="module")
def tracked(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, str]:
    """One cheap run: a 1.5 s walk BVH, controller pd, a tiny search, the legs hidden from 0.5 s to the end."""
    tmp = tmp_path_factory.mktemp("track")
    motion = _walk(tmp)
    config = tmp / "tiny.yaml"
    config.write_text(TINY)
    out = tmp / "out"
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = main(["track", str(motion), "--out", str(out), "--controller", "pd", "--config", str(config),
                   "--mask", "legs@0-0.5"])
    assert rc == 0
    return motion, out, buf.getvalue()


def test_outputs_exist_and_load_with_the_catalogue_readers(tracked: tuple[Path, Path, str]) -> None:
    motion, out, _ = tracked
    arrays, meta = read_npz(out / TRACK_SIM)
    assert set(SIM_ARRAYS) <= set(arrays)
    validate(meta, SIM.schema, str(out / TRACK_SIM))  # the simulate stage's own schema
    assert meta["variant"] == "masked" and meta["controller"] == "pd" and meta["pedestrian"] == motion.stem
    clip = read_sim_motion(out / TRACK_SIM)
    T = len(arrays["t"])
    assert clip.num_frames == T == 46
    # the mask the simulation used is the spec's: legs trusted on 0..0.5 s only, the rest always
    legs = SKELETON.indices(list(body_parts(limbs=True)["legs"]))
    t = arrays["t"] - arrays["t"][0]
    np.testing.assert_array_equal(arrays["mask"][:, legs], np.repeat((t <= 0.5 + 1e-9)[:, None], len(legs), axis=1))
    others = [j for j in range(24) if j not in legs]
    assert arrays["mask"][:, others].all()
    video = imageio.get_reader(out / TRACK_VIDEO)
    frame = video.get_data(0)
    panel = ReportSettings()
    assert frame.shape == (panel.panel_height, 2 * panel.panel_width, 3)  # input | simulation
    assert video.count_frames() == T
    video.close()


def test_metrics_json_and_the_printed_line(tracked: tuple[Path, Path, str]) -> None:
    _, out, printed = tracked
    m = json.loads((out / TRACK_METRICS).read_text())
    for joint_set in ("all", "tracked", "infilled"):
        assert np.isfinite(m[joint_set]["mpjpe_mm"]) and np.isfinite(m[joint_set]["g_mpjpe_mm"])
    for key in ("fs_mm", "fl_mm", "accel_mm"):
        assert np.isfinite(m["all"][key])
    assert m["falls"] == len(m["fall_events"]) and m["cpu_s_per_sim_s"] > 0
    assert m["variant"] == "masked" and m["mask"] == "legs@0-0.5" and m["terrain"] == "flat"
    r = m["retarget"]
    assert r["format"] == "bvh" and r["scale"] == pytest.approx(1.0, abs=1e-6) and abs(r["ground_offset_m"]) < 0.01
    assert r["bones"]["L_Knee"]["file_m"] == pytest.approx(r["bones"]["L_Knee"]["humanoid_m"], abs=1e-4)
    line = printed.splitlines()[0]
    assert all(word in line for word in LINE)
    assert f"MPJPE {m['all']['mpjpe_mm']:.1f} mm" in line and f"falls {m['falls']}" in line
    assert "retarget: bvh, unit m" in printed and "root scale 1 m per file unit" in printed


def test_the_bvh_reloads_with_the_simulated_joint_positions(tracked: tuple[Path, Path, str]) -> None:
    _, out, _ = tracked
    sim = read_sim_motion(out / TRACK_SIM)
    back = load_bvh(out / TRACK_BVH, fps=None)
    arrays, _ = read_npz(out / TRACK_SIM)
    assert back.num_frames == sim.num_frames
    err = np.linalg.norm(back.joint_positions() - arrays["joint_pos"], axis=-1)
    assert err.max() < 1e-3  # within 1 mm of what MuJoCo recorded


def _scaled_bvh(tmp: Path, factor: float, leg: float = 1.0) -> Path:
    """Our walk's BVH with every length x `factor` (a unit) and the leg bones x `leg` (a taller body)."""
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (3.0, 0.0)], speed=1.3, duration=0.5, seed=0))
    lines, joint = [], ""
    for row in bvh_text(clip).splitlines():
        head = row.strip().split(" ")
        if head[0] in ("ROOT", "JOINT"):
            joint = head[1]
        if head[0] == "OFFSET":
            k = factor * (leg if joint.split("_")[-1] in ("Knee", "Ankle") else 1.0)
            row = row[: row.index("OFFSET")] + "OFFSET " + " ".join(f"{k * float(v):.5f}" for v in head[1:])
        elif head[0] and head[0][0] in "-0123456789" and len(head) > 6:
            row = " ".join([f"{factor * float(v):.6f}" for v in head[:3]] + head[3:])
        lines.append(row)
    path = tmp / f"x{factor:g}_{leg:g}.bvh"
    path.write_text("\n".join(lines) + "\n")
    return path


def test_a_bvh_in_centimetres_of_a_taller_body_reports_its_bones_and_scale(tmp_path: Path) -> None:
    from pacerplus.pipeline.commands.motion import read_any

    path = _scaled_bvh(tmp_path, 100.0, leg=1.2)
    r = retarget_report(path, read_any(path))
    assert r["unit"] == "cm" and r["fit"] == pytest.approx(1 / 1.2, rel=2e-3)
    assert r["scale"] == pytest.approx(0.01 / 1.2, rel=2e-3)  # the root path: cm -> m, then the taller body onto ours
    knee = r["bones"]["L_Knee"]
    assert knee["from"] == "L_Hip" and knee["file_m"] == pytest.approx(1.2 * knee["humanoid_m"], rel=1e-3)
    assert knee["scaled_m"] == pytest.approx(knee["humanoid_m"], rel=2e-3)
    spine = r["bones"]["Spine"]  # not a leg bone: as long as ours in the file, shorter once fitted
    assert spine["file_m"] == pytest.approx(spine["humanoid_m"], rel=1e-3)


def test_the_printed_retarget_line_names_the_files_bones_beside_the_humanoids(tmp_path: Path) -> None:
    path = _scaled_bvh(tmp_path, 100.0, leg=1.2)
    r = retarget_report(path, read_motion(path))
    line = retarget_line(r, 0.0123)
    knee, spine = r["bones"]["L_Knee"], r["bones"]["Spine"]
    assert line.startswith("retarget: bvh, unit cm (0.01 m), fit x0.833 to the humanoid")
    assert f"L_Knee {knee['file_m']:.3f} -> {knee['humanoid_m']:.3f}" in line and abs(knee["file_m"] - 0.434) < 0.002
    assert f"Spine {spine['file_m']:.3f} -> {spine['humanoid_m']:.3f}" in line and "ground offset +12.3 mm" in line


def _amass_walk(tmp: Path) -> Path:
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (3.0, 0.0)], speed=1.3, duration=0.6, seed=1))
    return write_amass(clip, tmp / "walk_amass.npz")


@pytest.mark.parametrize("kind", ["deepmimic", "amass_on_a_raised_terrain"])
def test_other_formats_run_end_to_end(tmp_path: Path, capsys: pytest.CaptureFixture, kind: str) -> None:
    """DeepMimic and AMASS hold no skeleton: no bones reported; the reference is grounded on the terrain given."""
    motion = MOTIONS_DIR / "humanoid3d_walk.txt" if kind == "deepmimic" else _amass_walk(tmp_path)
    terrain = []
    if kind != "deepmimic":
        HeightGrid.flat((1.5, 0.0), 8.0, 0.1, z=0.25).save(tmp_path / "raised.npz")
        terrain = ["--terrain", str(tmp_path / "raised.npz")]
    (tmp_path / "tiny.yaml").write_text(TINY)
    out = tmp_path / "out"
    rc = main(["track", str(motion), "--out", str(out), "--controller", "pd", "--config", str(tmp_path / "tiny.yaml"),
               "--no-video", *terrain])
    printed = capsys.readouterr().out
    assert rc == 0 and not (out / TRACK_VIDEO).exists()
    raw = read_motion(motion)
    arrays, meta = read_npz(out / TRACK_SIM)
    m = json.loads((out / TRACK_METRICS).read_text())
    assert len(arrays["t"]) == raw.num_frames == m["frames"] and np.isfinite(m["all"]["mpjpe_mm"])
    assert m["retarget"]["bones"] == {} and "no bone lengths in the file" in printed.splitlines()[1]
    if terrain:
        assert meta["terrain"] == "heightgrid" and m["terrain"] == terrain[1]
        assert m["retarget"]["ground_offset_m"] == pytest.approx(grounded(raw, None)[1] + 0.25, abs=1e-6)
        ankles = SKELETON.indices(["L_Ankle", "R_Ankle"])  # ~5 cm over the sole
        assert arrays["joint_pos"][:, ankles, 2].min() > 0.27  # stood on the raised ground, not on z = 0
    else:
        assert meta["terrain"] == "flat" and m["retarget"]["format"] == "txt"


def test_formats_without_a_skeleton_say_so(tmp_path: Path) -> None:
    clip = generate(PedestrianSpec(path=[(0.0, 0.0), (3.0, 0.0)], speed=1.3, duration=0.5, seed=0))
    r = retarget_report(clip.save(tmp_path / "c.npz"), clip)
    assert r["bones"] == {} and r["scale"] == 1.0 and "no bone lengths" in r["note"]


def test_mask_spec_parsing() -> None:
    t = np.arange(31) / 30.0  # 0..1 s
    m = parse_mask_spec("legs@0.2-0.5, right_arm@none ,L_Wrist@0-0.1,L_Wrist@0.9-1", t)
    legs = SKELETON.indices(list(body_parts(limbs=True)["legs"]))
    inside = (t >= 0.2 - 1e-9) & (t <= 0.5 + 1e-9)
    assert (m[:, legs] == inside[:, None]).all()
    assert not m[:, SKELETON.indices(list(body_parts()["right_arm"]))].any()
    wrist = m[:, SKELETON.index("L_Wrist")]
    assert wrist[:4].all() and not wrist[4:27].any() and wrist[27:].all()  # the union of its two windows
    assert m[:, SKELETON.index("Pelvis")].all() and m[:, SKELETON.index("Head")].all()  # not named: trusted


@pytest.mark.parametrize("spec, message", [
    ("", "empty spec"),
    ("legs", "is not PART@A-B"),
    ("legs@2", "is not PART@A-B"),
    ("tail@0-1", "unknown part 'tail'"),
    ("legs@5-2", "ends (2 s) before it starts (5 s)"),
    ("legs@1.2.3-4", "not numbers"),
    ("legs@0-1,", "is not PART@A-B"),
])
def test_mask_spec_errors(spec: str, message: str) -> None:
    with pytest.raises(UsageError, match="--mask: .*" + message.replace("(", r"\(").replace(")", r"\)")):
        parse_mask_spec(spec, np.arange(10) / 30.0)


def test_a_non_empty_out_dir_is_refused_and_left_as_it_was(tracked: tuple[Path, Path, str], capsys: pytest.CaptureFixture) -> None:
    motion, out, _ = tracked
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc = main(["track", str(motion), "--out", str(out), "--controller", "pd"])
    err = capsys.readouterr().err.strip()
    assert rc == 3 and len(err.splitlines()) == 1 and "not empty" in err and "--force" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("name, content", [
    ("broken.bvh", "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0\n"),
    ("broken.npz", "not a zip archive"),
    ("missing.bvh", None),
    ("walk.fbx", "binary"),
])
def test_a_bad_motion_file_is_one_line(tmp_path: Path, capsys: pytest.CaptureFixture, name: str, content: str | None) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    rc = main(["track", str(path), "--out", str(tmp_path / "out"), "--no-video"])
    err = capsys.readouterr().err.strip()
    assert rc != 0 and len(err.splitlines()) == 1 and str(path) in err and "Traceback" not in err
    assert not (tmp_path / "out" / TRACK_SIM).exists()


def test_a_bad_mask_or_terrain_is_one_line_before_any_work(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    motion = _walk(tmp_path, 0.5)
    rc = main(["track", str(motion), "--out", str(tmp_path / "a"), "--mask", "wings@0-1"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "unknown part 'wings'" in err
    rc = main(["track", str(motion), "--out", str(tmp_path / "b"), "--terrain", str(tmp_path / "none.npz")])
    err = capsys.readouterr().err.strip()
    assert rc == 3 and len(err.splitlines()) == 1 and "terrain file not found" in err
    assert not (tmp_path / "a" / TRACK_SIM).exists() and not (tmp_path / "b" / TRACK_SIM).exists()


def test_an_unknown_controller_or_a_missing_policy_model_is_one_line_and_writes_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    motion = _walk(tmp_path, 0.5)
    with pytest.raises(SystemExit) as stop:  # argparse: a usage error naming the option and the choices
        main(["track", str(motion), "--out", str(tmp_path / "a"), "--controller", "foo"])
    err = capsys.readouterr().err
    assert stop.value.code == 2 and "--controller: invalid choice: 'foo'" in err and "guarded" in err
    config = tmp_path / "c.yaml"
    config.write_text(f"simulate: {{controller_params: {{policy: {{model: {tmp_path / 'none.onnx'}}}}}}}\n")
    rc = main(["track", str(motion), "--out", str(tmp_path / "b"), "--controller", "policy", "--config", str(config)])
    err = capsys.readouterr().err.strip()
    assert rc == 3 and len(err.splitlines()) == 1 and "policy model not found" in err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
