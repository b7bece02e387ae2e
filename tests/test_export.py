"""`pacerplus export` and `motion convert` of a sim.npz: round trips within 1 mm in the world frame,
timestamps kept, names from hostile ids, refusals (overwrite, unknown pedestrian, missing variant)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pygltflib as gl
import pytest

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.artefacts import read_npz, write_json, write_npz
from pacerplus.core.catalogue import SEGMENT, SIM, read_sim_motion
from pacerplus.core.config import load_config
from pacerplus.core.errors import InputError
from pacerplus.core.names import path_component
from pacerplus.core.stage import StageContext
from pacerplus.motion.amass import load_amass
from pacerplus.motion.bvh import load_bvh
from pacerplus.motion.gltf import read_glb
from pacerplus.motion.procedural import PedestrianSpec, generate
from pacerplus.pipeline.cli import main
from pacerplus.pipeline.registry import run_stage

SEG, PED, HOSTILE = "seg", "p1", "../a b/$(x)"
SHIFT = np.array([41230.0, -17470.0, 0.0])  # far from the origin: float32 glTF keys would lose mm without the anchor
T0 = 1_700_000_000.25  # epoch seconds, as a Waymo log's


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A run folder with segment.json and the simulate stage's own sim.npz (both variants) of a short walk;
    the hostile pedestrian's files are p1's, with a fall frame flagged and one timestamp 2 us off the grid."""
    run = tmp_path_factory.mktemp("run")
    walk = generate(PedestrianSpec(path=[[0.0, 0.0], [3.0, 0.0]], speed=1.3, seed=0)).slice(0, 18)
    walk = walk.transformed(0.4, SHIFT)
    walk.t0 = T0
    seg_dir = run / SEG
    mask = np.ones((walk.num_frames, 24), bool)
    mask[:, SKELETON.parts["left_arm"]] = False
    write_npz(seg_dir / "pose3d" / PED / "reference.npz", meta=walk.to_meta(), root_pos=walk.root_pos,
              local_quat=walk.local_quat, conf=mask.astype(float))
    write_npz(seg_dir / "masks" / PED / "mask.npz", meta={"fps": 30.0}, mask=mask, t=walk.times)
    cfg = load_config(overrides={"simulate": {"search": {"beam": 2, "samples": 3, "lookahead_steps": 3}}})
    run_stage(StageContext("simulate", cfg, run, run, SEG, PED))
    for variant in ("masked", "full"):
        arrays, meta = read_npz(SIM.path(seg_dir, PED, variant=variant))
        arrays["fall"] = arrays["fall"].copy()
        arrays["fall"][5] = True
        arrays["t"] = arrays["t"] + 2e-6 * (np.arange(len(arrays["t"])) == 7)  # log times, not t0 + k / 30
        write_npz(SIM.path(seg_dir, HOSTILE, variant=variant), meta={**meta, "pedestrian": HOSTILE}, **arrays)
    write_json(SEGMENT.path(seg_dir), {"segment": SEG, "pedestrians": sorted([PED, HOSTILE]), "origin_shift": [0.0, 0.0, 0.0],
                                       "pedestrian_dirs": {p: path_component(p) for p in (PED, HOSTILE)}})
    return run


def _sim(run_dir: Path, ped: str = PED, variant: str = "masked") -> dict[str, np.ndarray]:
    return read_npz(SIM.path(run_dir / SEG, ped, variant=variant))[0]


def _export(run_dir: Path, out: Path, fmt: str, *extra: str) -> int:
    return main(["export", str(run_dir), "--format", fmt, "--out", str(out), *extra])


def test_read_sim_motion_is_the_simulated_world_motion(run_dir: Path) -> None:
    sim = _sim(run_dir, HOSTILE)
    clip = read_sim_motion(SIM.path(run_dir / SEG, HOSTILE, variant="masked"))
    assert clip.fps == 30.0 and clip.t0 == sim["t"][0] and clip.num_frames == len(sim["t"])
    np.testing.assert_array_equal(clip.meta["timestamps"], sim["t"])
    assert clip.meta["fall_frames"] == [5] and clip.meta["pedestrian"] == HOSTILE and clip.meta["variant"] == "masked"
    # MuJoCo's own body positions, written by the stage, in the world frame
    np.testing.assert_allclose(clip.joint_positions(), sim["joint_pos"], atol=1e-6)
    assert np.linalg.norm(sim["joint_pos"][0, 0, :2] - SHIFT[:2]) < 1.0


def test_read_sim_motion_refuses_what_is_not_a_sim(tmp_path: Path) -> None:
    write_npz(tmp_path / "clip.npz", meta={}, root_pos=np.zeros((3, 3)), local_quat=np.zeros((3, 24, 4)))
    with pytest.raises(InputError, match=r"clip\.npz: not a simulated motion .*'qpos'"):
        read_sim_motion(tmp_path / "clip.npz")
    write_npz(tmp_path / "bad.npz", meta={}, qpos=np.zeros((3, 75)), t=np.arange(3) / 30, fall=np.zeros(3, bool))
    with pytest.raises(InputError, match=r"bad\.npz: sim\.npz arrays qpos \(3, 75\)"):
        read_sim_motion(tmp_path / "bad.npz")


@pytest.mark.parametrize("fmt", ["bvh", "amass", "glb"])
def test_export_round_trip_gives_the_world_joint_positions_within_1mm(run_dir: Path, tmp_path: Path, fmt: str,
                                                                       capsys) -> None:
    assert _export(run_dir, tmp_path, fmt, "--pedestrian", PED) == 0
    stem = tmp_path / f"{PED}.masked"
    printed = capsys.readouterr().out
    sim = _sim(run_dir)
    if fmt == "bvh":
        back = load_bvh(Path(f"{stem}.bvh")).joint_positions()
    elif fmt == "amass":
        back = load_amass(Path(f"{stem}.npz")).joint_positions()
        arrays, _ = read_npz(Path(f"{stem}.npz"))
        np.testing.assert_array_equal(arrays["timestamps"], sim["t"])
        assert float(arrays["t0"]) == sim["t"][0] and str(arrays["pedestrian"]) == PED
        np.testing.assert_array_equal(arrays["fall"], sim["fall"])
    else:
        g = read_glb(Path(f"{stem}.glb"))
        back = g.positions[:, [g.names.index(n) for n in SKELETON.names]]
        np.testing.assert_allclose(g.times, np.arange(len(sim["t"])) / 30, atol=1e-6)
        np.testing.assert_array_equal(g.extras["timestamps"], sim["t"])
    assert back.shape == sim["joint_pos"].shape
    assert np.abs(back - sim["joint_pos"]).max() < 1e-3, f"{fmt}: {np.abs(back - sim['joint_pos']).max() * 1000:.3f} mm"
    assert str(stem) in printed and "exported 1 pedestrian(s)" in printed


def test_bvh_sidecar_holds_the_pedestrians_timestamps(run_dir: Path, tmp_path: Path) -> None:
    assert _export(run_dir, tmp_path, "bvh", "--variant", "full") == 0
    for ped in (PED, HOSTILE):
        side = json.loads((tmp_path / f"{path_component(ped)}.full.json").read_text())
        sim = _sim(run_dir, ped, "full")
        assert side["timestamps"] == [float(x) for x in sim["t"]] and side["t0"] == float(sim["t"][0])
        assert side["pedestrian"] == ped and side["segment"] == SEG and side["variant"] == "full"
        assert side["fall_frames"] == ([5] if ped == HOSTILE else []) and side["fps"] == 30.0
        assert side["source"] == str(SIM.path(run_dir / SEG, ped, variant="full")) and side["software_version"]


def test_hostile_pedestrian_id_names_no_path(run_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert _export(run_dir, out, "glb", "--pedestrian", HOSTILE) == 0
    assert [p.name for p in out.iterdir()] == [f"{path_component(HOSTILE)}.masked.glb"]
    assert not (tmp_path / "a b").exists() and not list(tmp_path.glob("*.glb"))


def test_glb_is_structurally_sound(run_dir: Path, tmp_path: Path) -> None:
    assert _export(run_dir, tmp_path, "glb", "--pedestrian", PED) == 0
    path = tmp_path / f"{PED}.masked.glb"
    g = gl.GLTF2.load_binary(str(path))
    T = len(_sim(run_dir)["t"])
    assert g.asset.version == "2.0" and g.scenes[g.scene].nodes == [0]
    names = [n.name for n in g.nodes]
    assert names[0] == "world" and names[1:] == list(SKELETON.names)
    for j in range(1, SKELETON.num_joints):  # the skeleton's hierarchy, rest offsets as translations
        parent = next(i for i, n in enumerate(g.nodes) if j + 1 in (n.children or []))
        assert parent == SKELETON.parents[j] + 1
        np.testing.assert_allclose(g.nodes[j + 1].translation, SKELETON.offsets[j])
    anim = g.animations[0]
    assert len(anim.channels) == 25 and {c.target.path for c in anim.channels} == {"translation", "rotation"}
    blob = g.binary_blob()
    time_acc = g.accessors[anim.samplers[0].input]
    assert time_acc.count == T and time_acc.min == [0.0] and time_acc.max == pytest.approx([(T - 1) / 30])
    sim_clip = read_sim_motion(SIM.path(run_dir / SEG, PED, variant="masked"))
    for ch in anim.channels:
        out = g.accessors[anim.samplers[ch.sampler].output]
        assert out.count == T and out.componentType == gl.FLOAT
        view = g.bufferViews[out.bufferView]
        if ch.target.path == "rotation":
            q = np.frombuffer(blob, np.float32, T * 4, view.byteOffset).reshape(T, 4)
            np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-6)
            wxyz = sim_clip.local_quat[:, ch.target.node - 1]
            assert np.abs(np.abs(np.sum(q * wxyz[:, [1, 2, 3, 0]], axis=1)) - 1).max() < 1e-5  # x, y, z, w order
    for mesh in g.meshes:
        pos = g.accessors[mesh.primitives[0].attributes.POSITION]
        assert pos.min is not None and pos.max is not None and len(pos.min) == 3
    assert g.scenes[0].extras["t0"] == T0 and anim.extras["t0"] == T0


def test_existing_output_is_refused_without_force(run_dir: Path, tmp_path: Path, capsys) -> None:
    target = tmp_path / f"{PED}.masked.npz"
    target.write_bytes(b"keep me")
    assert _export(run_dir, tmp_path, "amass", "--pedestrian", PED) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(target) in err and "--force" in err
    assert target.read_bytes() == b"keep me"
    assert _export(run_dir, tmp_path, "amass", "--pedestrian", PED, "--force") == 0
    assert load_amass(target).num_frames == len(_sim(run_dir)["t"])


@pytest.mark.parametrize("case, pattern", [
    ("unknown", r"unknown pedestrian\(s\) 'nobody'"),
    ("variant", r"no 'full' simulation for pedestrian\(s\) 'p1' \(missing .*sim\.npz"),
    ("empty", r"no segment in the run"),
    ("segment", r"no segment 'other'"),
])
def test_refusals_are_one_line(run_dir: Path, tmp_path: Path, capsys, case: str, pattern: str) -> None:
    run = run_dir
    args = ["--pedestrian", PED]
    if case == "unknown":
        args = ["--pedestrian", "nobody"]
    elif case == "variant":
        run = tmp_path / "run"
        shutil.copytree(run_dir, run)
        shutil.rmtree(SIM.path(run / SEG, PED, variant="full").parent)
        args += ["--variant", "full"]
    elif case == "empty":
        run = tmp_path / "empty"
        run.mkdir()
    else:
        args += ["--segment", "other"]
    out = tmp_path / "out"
    assert _export(run, out, "bvh", *args) == 3
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    import re

    assert re.search(pattern, err), err
    assert not out.exists()


def test_motion_convert_reads_sim_npz(run_dir: Path, tmp_path: Path) -> None:
    src = SIM.path(run_dir / SEG, PED, variant="masked")
    assert main(["motion", "convert", str(src), "-o", str(tmp_path / "out.bvh")]) == 0
    back = load_bvh(tmp_path / "out.bvh").joint_positions()
    assert np.abs(back - _sim(run_dir)["joint_pos"]).max() < 1e-3
    assert main(["motion", "convert", str(src), "-o", str(tmp_path / "out.npz")]) == 0
    arrays, meta = read_npz(tmp_path / "out.npz")
    assert meta["t0"] == T0 and meta["timestamps"] == [float(x) for x in _sim(run_dir)["t"]]
