"""Honest synthetic sensors and people: LiDAR noise / dropout / divergence, varied bodies, textured clothing."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import mujoco
import numpy as np
import pytest

from pacerplus.body.skeleton import SKELETON, fk_numpy, foot_lowest_points
from pacerplus.core.artefacts import read_npz
from pacerplus.io.waymo.reader import SegmentReader
from pacerplus.synth import ego as ego_motion
from pacerplus.synth.bodies import leg_length, sample_body, scenario_bodies, standing_height
from pacerplus.synth.generate import generate_segment
from pacerplus.synth.lidar import TopLidar, _edges
from pacerplus.synth.looks import clothing
from pacerplus.synth.motion import pedestrian_clip, pedestrian_motions
from pacerplus.synth.pedestrians import pose_pedestrian
from pacerplus.synth.presets import preset_scenarios
from pacerplus.synth.scene import build_scene
from pacerplus.synth.spec import BodyVariation, LidarNoise
from pacerplus.synth.terrain import terrain_height
from pacerplus.synth.truth import truth_joints, truth_dir


def _bench(name: str):
    return next(s for s in preset_scenarios("benchmark", 0) if s.name == name)


@pytest.fixture(scope="module")
def posed_scene():
    """The benchmark's walk_flat scene, its pedestrian on its own body at frame 30, ego at t = 0."""
    sc = _bench("walk_flat")
    ground = lambda x, y: terrain_height(sc.terrain, x, y)  # noqa: E731
    _, posed, _ = pedestrian_motions(sc, 2.0, 0.0, ground)
    scene = build_scene(sc, [p.skeleton for p in posed])
    pose_pedestrian(scene.data, scene.ped_mocap[0], posed[0], 30)
    mujoco.mj_forward(scene.model, scene.data)
    return sc, scene, ego_motion.world_from_vehicle(sc.ego, np.zeros(1))[0]


def _ranges(sc, scene, wfv, noise, seed=0):
    scan = TopLidar(replace(sc.lidar, noise=noise), seed=seed).scan(scene, wfv, None)
    return scan.range_image[..., 0], scan


def test_range_noise_and_dropout_statistics(posed_scene) -> None:
    sc, scene, wfv = posed_scene
    clean, _ = _ranges(sc, scene, wfv, None)
    plain = LidarNoise(dropout_grazing=0.0, dropout_far=0.0, divergence=0.0, sub_rays=1)
    noisy, _ = _ranges(sc, scene, wfv, plain)
    had = clean > 0
    both = had & (noisy > 0)
    err = noisy[both] - clean[both]
    assert np.std(err) == pytest.approx(0.02, rel=0.05)  # ~40 000 returns: the estimate is good to < 1 %
    assert abs(np.mean(err)) < 0.001
    assert 1 - both.sum() / had.sum() == pytest.approx(0.02, abs=0.004)
    assert not (noisy > 0)[~had].any()  # no return where there was nothing
    # grazing incidence and far range lose more returns
    _, clean_scan = _ranges(sc, scene, wfv, replace(plain, range_sigma=0.0, dropout=0.0))
    graze, _ = _ranges(sc, scene, wfv, replace(plain, dropout=0.0, dropout_grazing=0.5))
    cos = (clean_scan.range_image[..., 1] - 0.1) / 0.6 / np.exp(-np.maximum(clean, 0) / 60.0)  # intensity -> |cos|
    lost = had & (graze <= 0)
    steep, flat = had & (cos > 0.8), had & (cos < 0.2)
    assert lost[flat].mean() > 0.35 and lost[steep].mean() < 0.12
    far, _ = _ranges(sc, scene, wfv, replace(plain, dropout=0.0, dropout_far=0.5))
    lost = had & (far <= 0)
    assert lost[had & (clean > 30)].mean() > 3 * lost[had & (clean < 10)].mean()


def test_lidar_noise_is_deterministic_from_the_seed(posed_scene) -> None:
    sc, scene, wfv = posed_scene
    a, _ = _ranges(sc, scene, wfv, LidarNoise(), seed=(0, "walk_flat"))
    b, _ = _ranges(sc, scene, wfv, LidarNoise(), seed=(0, "walk_flat"))
    c, _ = _ranges(sc, scene, wfv, LidarNoise(), seed=(1, "walk_flat"))
    d, _ = _ranges(sc, scene, wfv, LidarNoise(), seed=(0, "turn_flat"))
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c) and not np.array_equal(a, d)


def test_beam_divergence_mixes_ranges_at_edges_only(posed_scene) -> None:
    sc, scene, wfv = posed_scene
    exact = LidarNoise(range_sigma=0.0, dropout=0.0, dropout_grazing=0.0, dropout_far=0.0, divergence=0.0, sub_rays=1)
    clean, scan = _ranges(sc, scene, wfv, exact)
    assert np.array_equal(clean, _ranges(sc, scene, wfv, None)[0])  # one exact ray = the ideal LiDAR
    # every pixel's sub-rays cast (no pedestrian boxes given): the scan's shortcut (sub-rays only
    # next to a change of geom) must lose next to nothing
    wide, _ = _ranges(sc, scene, wfv, replace(exact, sub_rays=5, divergence=0.003))
    edge = _edges(scan.geom)
    both = (clean > 0) & (wide > 0)
    diff = np.abs(wide - clean)
    moved = both & (diff > 0.05)
    assert moved.sum() > 100  # edges of the person, props and buildings smear
    assert moved[edge].sum() >= 0.99 * moved.sum()  # ... and hardly anything else
    inner = diff[both & ~edge & (clean < 25)]
    assert np.quantile(inner, 0.99) < 0.005 and np.quantile(inner, 0.999) < 0.01
    # as generate scans (sub-rays cast only at static edges and towards the pedestrians' boxes)
    lidar = TopLidar(replace(sc.lidar, noise=replace(exact, sub_rays=5, divergence=0.003)))
    static_only = lidar.scan(scene, wfv, []).range_image[..., 0]
    assert (both & (np.abs(static_only - clean) > 0.05) & edge).sum() > 0.5 * moved.sum()  # static edges smear too
    owner = np.where(scan.geom >= 0, scene.geom_owner[np.maximum(scan.geom, 0)], -99)
    person = owner == 0
    near_person = person | np.roll(person, 1, 1) | np.roll(person, -1, 1)
    assert (moved & near_person).any()  # some returns land between the person and what is behind


def test_bodies_are_drawn_within_range_and_differ_from_the_skeleton() -> None:
    var = BodyVariation()
    bodies = [sample_body(var, s) for s in range(60)]
    heights = np.array([b.height for b in bodies])
    assert heights.min() >= 1.5 and heights.max() <= 1.95 and np.ptp(heights) > 0.3
    for b in bodies:
        assert standing_height(b.skeleton) == pytest.approx(b.height, abs=1e-9)
        for k, v in b.factors.items():
            lo, hi = getattr(var, k)
            assert lo <= v <= hi
        rel = np.linalg.norm(b.skeleton.offsets[1:] - SKELETON.offsets[1:], axis=1) / np.linalg.norm(SKELETON.offsets[1:], axis=1)
        assert np.median(rel) > 0.01  # not the fitted skeleton
    ratio = np.array([b.leg_length() / standing_height(b.skeleton) for b in bodies])
    assert np.ptp(ratio) > 0.03  # proportions vary, not only the size
    radius = np.array([b.skeleton.geoms[SKELETON.index("Chest")]["r"] / b.scale for b in bodies])
    assert np.ptp(radius) / radius.mean() > 0.2  # girth varies
    again = sample_body(var, 7)
    assert again.factors == bodies[7].factors and again.height == bodies[7].height
    assert sample_body(var, 8).height != bodies[7].height


@pytest.mark.parametrize("tall", [True, False])
def test_clip_on_the_body_keeps_the_feet_and_has_the_bodys_legs(tall: bool) -> None:
    sc = _bench("curb_step_up")
    seeds = sorted(range(40), key=lambda s: sample_body(sc.bodies, s).leg_length())
    sc = replace(sc, pedestrians=(replace(sc.pedestrians[0], palette_seed=seeds[-1 if tall else 0]),))
    ground = lambda x, y: terrain_height(sc.terrain, x, y)  # noqa: E731
    std = pedestrian_clip(sc.pedestrians[0], 2.9, 0.0, ground)
    clips, posed, bodies = pedestrian_motions(sc, 2.9, 0.0, ground)
    body, pos, quat = bodies[0], posed[0].positions, posed[0].rotations
    assert body is not None and abs(body.leg_length() - leg_length(SKELETON)) > 0.08
    for side in ("L", "R"):
        h, k, a = (SKELETON.index(f"{side}_{j}") for j in ("Hip", "Knee", "Ankle"))
        legs = np.linalg.norm(pos[:, k] - pos[:, h], axis=1) + np.linalg.norm(pos[:, a] - pos[:, k], axis=1)
        assert np.allclose(legs, body.leg_length(side), atol=1e-9)
    std_pos, std_quat = std.fk()
    low_std, low = foot_lowest_points(std_pos, std_quat), foot_lowest_points(pos, quat, body.skeleton)
    planted = np.abs(low_std[..., 2] - ground(low_std[..., 0], low_std[..., 1])) < 0.005
    assert planted[:, [0, 2]].sum() > 30
    gap = low[..., 2] - ground(low[..., 0], low[..., 1])
    assert np.abs(gap[:, [0, 2]][planted[:, [0, 2]]]).max() < 0.015  # planted heels stay on the ground ...
    slide = np.linalg.norm(low[..., :2] - low_std[..., :2], axis=-1)[:, [0, 2]][planted[:, [0, 2]]]
    assert slide.max() < 0.02  # ... where the clip put them
    assert np.allclose(fk_numpy(clips[0].root_pos, clips[0].local_quat, body.skeleton)[0], pos)


def test_clothing_is_varied_and_textured() -> None:
    palettes = [clothing(s, varied=True) for s in range(40)]
    assert len({p["shirt_pattern"] for p in palettes}) >= 4
    assert len({p["shirt"] for p in palettes}) == 40  # tinted: every person's colour its own
    assert {k: clothing(3)[k] for k in ("sleeves",)} == {"sleeves": palettes[3]["sleeves"]}
    sc = _bench("crossing_group")
    scene = build_scene(sc, [b.skeleton for b in scenario_bodies(sc)])
    m = scene.model
    for ped in sc.pedestrians:
        g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"ped/{ped.ped_id}/L_Knee/shape")
        mat = m.geom_matid[g]
        assert mat >= 0
        tex = m.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB]
        assert tex >= 0 and mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_TEXTURE, tex).startswith(f"ped/{ped.ped_id}/")
    flat = build_scene(replace(sc, textured_clothing=False)).model
    assert (flat.geom_matid[[mujoco.mj_name2id(flat, mujoco.mjtObj.mjOBJ_GEOM, f"ped/{p.ped_id}/L_Knee/shape")
                             for p in sc.pedestrians]] < 0).all()


@pytest.fixture(scope="module")
def honest_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """One short, small benchmark scenario generated with everything honest on."""
    sc = replace(_bench("wave_stand"), duration=1.0, width=200, height=134)
    out = tmp_path_factory.mktemp("honest")
    seg = "synth_benchmark_wave_stand_seed0"
    generate_segment(sc, seg, out, 0, preset="benchmark")
    return out, seg


def test_truth_holds_the_body_and_the_log_does_not(honest_log) -> None:
    out, seg = honest_log
    root = truth_dir(out, seg)
    rec = json.loads((root / "bodies" / "ped_0.json").read_text())
    t, joints = truth_joints(root, "ped_0")
    assert joints.shape == (len(t), 24, 3)
    h, k, a = (SKELETON.index(n) for n in ("L_Hip", "L_Knee", "L_Ankle"))
    legs = np.linalg.norm(joints[:, k] - joints[:, h], axis=1) + np.linalg.norm(joints[:, a] - joints[:, k], axis=1)
    assert np.allclose(legs, rec["leg_length"], atol=1e-5)
    assert abs(rec["leg_length"] - leg_length(SKELETON)) > 0.02
    body = sample_body(BodyVariation(), _bench("wave_stand").pedestrians[0].palette_seed)
    assert rec["standing_height"] == pytest.approx(body.height)
    # the pedestrian the sensors see is that body: its 3D box is as tall as it (+ hair, ~2 cm) before the wave
    boxes = SegmentReader(out, seg).read("lidar_box").column("[LiDARBoxComponent].box.size.z").to_numpy()[:3]
    assert np.all(np.abs(boxes - body.height - 0.02) < 0.03)
    assert abs(body.height - standing_height(SKELETON)) > 0.06
    # nothing of the body outside ground_truth/
    logged = [p for p in out.rglob("*") if p.is_file() and "ground_truth" not in p.parts]
    assert logged and not any("bod" in p.name for p in logged)
    for p in logged:
        assert b"standing_height" not in p.read_bytes()
    _, meta = read_npz(root / "pedestrians" / "ped_0.npz")
    assert meta["body_file"] == "bodies/ped_0.json"
