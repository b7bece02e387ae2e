"""MuJoCo humanoid: model facts, state <-> motion frame round trip, standing on flat, piecewise-flat (boxes) and hfield terrain."""

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.body.humanoid import (
    Colors,
    add_humanoid,
    build_humanoid,
    build_humanoid_spec,
    flat_rectangles,
    frame_from_state,
    humanoid_index,
    joint_positions_from_state,
    new_scene_spec,
    set_state_from_frame,
    standing_qpos,
    total_mass,
)
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import from_scipy
from pacerplus.body.skeleton import SKELETON, centre_of_mass, fk_numpy


def random_clip(T=4, seed=0) -> MotionClip:
    rng = np.random.default_rng(seed)
    lq = from_scipy(Rotation.from_rotvec(rng.normal(scale=0.6, size=(T * 24, 3))), (T, 24))
    root = rng.normal(size=(T, 3)) + [0, 0, 1.0]
    return MotionClip(root, lq)


def test_model_structure():
    m = build_humanoid()
    assert (m.nq, m.nv, m.nu) == (76, 75, 69)
    assert abs(total_mass(m) - 70.0) < 0.5
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert np.isclose(m.opt.timestep, 1 / 120)
    assert np.all(m.actuator_forcelimited == 0)
    kp = m.actuator_gainprm[:, 0]
    assert kp[0] == SKELETON.gains[1, 0]  # L_Hip x
    assert np.all(m.dof_armature[6:] == 0.01)
    assert [m.body(i).name for i in range(1, 25)] == list(SKELETON.names)


def test_set_state_and_read_back_matches_fk_below_1mm():
    clip = random_clip()
    m = build_humanoid()
    d = mujoco.MjData(m)
    ref, _ = fk_numpy(clip.root_pos, clip.local_quat)
    for k in range(clip.num_frames):
        set_state_from_frame(m, d, clip, k)
        sim = joint_positions_from_state(m, d)
        assert np.abs(sim - ref[k]).max() < 1e-3
        root, lq = frame_from_state(m, d)
        back, _ = fk_numpy(root[None], lq[None])
        assert np.abs(back[0] - ref[k]).max() < 1e-6


def test_centre_of_mass_matches_mujoco():
    clip = random_clip(T=3, seed=4)
    m = build_humanoid()
    d = mujoco.MjData(m)
    pos, quat = fk_numpy(clip.root_pos, clip.local_quat)
    com = centre_of_mass(pos, quat)
    pelvis = humanoid_index(m).body_ids[0]
    for k in range(clip.num_frames):
        set_state_from_frame(m, d, clip, k)
        mujoco.mj_forward(m, d)
        assert np.abs(com[k] - d.subtree_com[pelvis]).max() < 1e-4


def _stand(m, d, seconds, xy=(0.0, 0.0), ground_z=0.0):
    d.qpos[:] = standing_qpos(xy=xy, ground_z=ground_z)
    d.ctrl[:] = d.qpos[7:]
    mujoco.mj_forward(m, d)
    lowest_pelvis = np.inf
    for _ in range(int(round(seconds / m.opt.timestep))):
        mujoco.mj_step(m, d)
        lowest_pelvis = min(lowest_pelvis, d.qpos[2] - ground_z)
    return lowest_pelvis


def test_standing_pd_rest_pose_flat_10s():
    m = build_humanoid()
    d = mujoco.MjData(m)
    lowest = _stand(m, d, 10.0)
    assert lowest > 0.8, f"pelvis dropped to {lowest:.2f} m"
    assert np.linalg.norm(d.qpos[:2]) < 0.1


def test_hfield_surface_matches_heightgrid():
    xs = np.arange(60)
    ys = np.arange(50)
    heights = 0.3 + 0.02 * (xs[None, :] - 30) * 0.1 + 0.01 * ys[:, None] * 0.1  # tilted plane
    grid = HeightGrid(origin=(-1.5, -1.25), cell=0.05, heights=heights)
    m = build_humanoid(terrain=grid)
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    rng = np.random.default_rng(0)
    geomid = np.zeros(1, np.int32)
    for xy in rng.uniform([-1.2, -1.0], [1.2, 1.0], size=(10, 2)):
        dist = mujoco.mj_ray(m, d, np.array([xy[0], xy[1], 5.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid)
        assert abs((5.0 - dist) - grid.height_at(xy)) < 2e-3


def test_standing_on_a_bumpy_heightfield():
    rng = np.random.default_rng(1)
    heights = 0.3 + rng.uniform(-0.004, 0.004, size=(40, 40))
    grid = HeightGrid(origin=(-1.0, -1.0), cell=0.05, heights=heights)
    m = build_humanoid(terrain=grid)
    d = mujoco.MjData(m)
    ground = float(grid.height_at(np.zeros(2)))
    lowest = _stand(m, d, 5.0, ground_z=ground + 0.004)
    assert lowest > 0.8, f"pelvis dropped to {lowest:.2f} m above the terrain"


def test_two_coloured_humanoids_in_one_scene():
    spec = new_scene_spec()
    add_humanoid(spec, "p0_", Colors(shirt=(1, 0, 0, 1)))
    add_humanoid(spec, "p1_", Colors(shirt=(0, 1, 0, 1)), root_pos=(2.0, 0.0, 1.0))
    m = spec.compile()
    assert (m.nq, m.nu) == (152, 138)
    d = mujoco.MjData(m)
    clip = random_clip(T=2)
    set_state_from_frame(m, d, clip, 1, prefix="p1_")
    ref, _ = fk_numpy(clip.root_pos, clip.local_quat)
    assert np.abs(joint_positions_from_state(m, d, "p1_") - ref[1]).max() < 1e-3
    assert np.allclose(m.geom("p0_Chest_geom").rgba, [1, 0, 0, 1])
    assert np.allclose(m.geom("p1_Chest_geom").rgba, [0, 1, 0, 1])
    assert humanoid_index(m, "p1_").qpos_adr == 76


def test_piecewise_flat_grid_is_built_from_boxes_and_matches_its_heights():
    xs = np.arange(-1.0, 3.0, 0.02)
    heights = np.where((xs >= 1.0) & (xs < 2.0), 0.1, 0.0)[None].repeat(100, 0)  # a 10 cm curb up and down
    grid = HeightGrid(origin=(-1.0, -1.0), cell=0.02, heights=heights)
    assert [r[-1] for r in flat_rectangles(grid.heights)] == pytest.approx([0.0, 0.1, 0.0])
    m = build_humanoid(terrain=grid)
    world = [g for g in range(m.ngeom) if m.geom_bodyid[g] == 0]
    assert [int(m.geom_type[g]) for g in world] == [int(mujoco.mjtGeom.mjGEOM_BOX)] * 3
    d = mujoco.MjData(m)
    d.qpos[:3] = [1e3, 1e3, 50.0]  # the humanoid out of the rays' way
    mujoco.mj_forward(m, d)
    geomid = np.zeros(1, np.int32)
    for x in (-0.5, 0.99, 1.01, 1.5, 1.99, 2.01, 2.9):  # the step sits at the cell boundary
        dist = mujoco.mj_ray(m, d, np.array([x, 0.0, 5.0]), np.array([0, 0, -1.0]), None, 1, -1, geomid)
        assert 5.0 - dist == pytest.approx(0.1 if 1.0 <= x < 2.0 else 0.0, abs=1e-9)
    bumpy = HeightGrid(origin=(-1.0, -1.0), cell=0.05, heights=np.random.default_rng(0).uniform(0, 0.004, (40, 40)))
    assert flat_rectangles(bumpy.heights) is None
    hf = build_humanoid(terrain=bumpy)
    assert [int(hf.geom_type[g]) for g in range(hf.ngeom) if hf.geom_bodyid[g] == 0] == [int(mujoco.mjtGeom.mjGEOM_HFIELD)]
