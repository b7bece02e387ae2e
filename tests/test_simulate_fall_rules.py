"""The simulator's fall rules (search.fall_reason / BeamSearch.is_fallen) on terrain that is not at z = 0:
the pelvis height is measured from the ground under the pelvis, and a non-foot body pressing the
ground (deeper than 2 mm) is a fall where a foot doing the same is not."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON, a_pose_local_quat, standing_root_height
from pacerplus.stages.simulate.controllers import ReferencePD
from pacerplus.stages.simulate.model import build_sim_model, qpos_from_pose
from pacerplus.stages.simulate.search import BeamSearch, SearchConfig, fall_reason
from pacerplus.stages.simulate.target import build_target


def _arm_out() -> np.ndarray:
    """The A-pose with the right arm raised sideways (hand 0.63 m out, clear of the legs)."""
    lq = a_pose_local_quat()
    j = SKELETON.index("R_Shoulder")
    (w1, x1, y1, z1), (w2, x2) = lq[j], (np.cos(-0.35), np.sin(-0.35))
    lq[j] = [w1 * w2 - x1 * x2, w1 * x2 + x1 * w2, y1 * w2 + z1 * x2, z1 * w2 - y1 * x2]  # lq[j] * rot_x(-0.7)
    return lq


LQ = _arm_out()
STAND = standing_root_height(LQ)  # pelvis height with the soles on the ground


def _search(terrain: HeightGrid) -> BeamSearch:
    clip = MotionClip.static(LQ, np.array([0.0, 0.0, STAND]), 3)
    sim = build_sim_model(terrain, 1 / 60)
    return BeamSearch(sim, build_target(clip, np.ones((3, 24), bool), terrain), ReferencePD(), SearchConfig(fall_height=0.5),
                      terrain, np.random.default_rng(0))


def _state(search: BeamSearch, root: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(search.sim.model)
    d.qpos[:] = qpos_from_pose(root, LQ)
    mujoco.mj_forward(search.sim.model, d)
    state = np.empty(search.sim.nstate)
    mujoco.mj_getState(search.sim.model, d, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    return state


def _reason(search: BeamSearch, root: np.ndarray) -> str | None:
    d = mujoco.MjData(search.sim.model)
    mujoco.mj_setState(search.sim.model, d, _state(search, root), mujoco.mjtState.mjSTATE_FULLPHYSICS)
    mujoco.mj_forward(search.sim.model, d)
    return fall_reason(search.sim, d, float(search.ground_z(d.qpos[None, :2])[0]), search.cfg.fall_height)


@pytest.mark.parametrize("ground", [-3.0, 2.5])
def test_pelvis_height_is_measured_from_the_terrain_under_it(ground: float) -> None:
    search = _search(HeightGrid.flat((0.0, 0.0), 4.0, 0.1, z=ground))
    try:
        # standing on terrain 3 m below z = 0: the absolute pelvis height (-2.1 m) is no fall
        assert _reason(search, np.array([0.0, 0.0, ground + STAND + 0.002])) is None
        assert not search.is_fallen(_state(search, np.array([0.0, 0.0, ground + STAND + 0.002])))
        # 0.49 m above the terrain is a fall, whatever the absolute height (2.99 m on the raised terrain)
        assert _reason(search, np.array([0.0, 0.0, ground + 0.49])) == "pelvis_low"
        assert search.is_fallen(_state(search, np.array([0.0, 0.0, ground + 0.49])))
    finally:
        search.close()


def test_pelvis_height_follows_a_slope_under_the_pelvis() -> None:
    xs = (np.arange(60) + 0.5) * 0.1 - 3.0
    grid = HeightGrid(origin=(-3.0, -3.0), cell=0.1, heights=np.tile(1.0 + 0.2 * xs, (60, 1)))  # 1:5 slope in x
    search = _search(grid)
    try:
        z = float(search.ground_z(np.array([[2.0, 0.0]]))[0])
        assert z == pytest.approx(1.4, abs=1e-9)
        assert _reason(search, np.array([2.0, 0.0, z + 0.49])) == "pelvis_low"
        assert _reason(search, np.array([2.0, 0.0, 0.49 + 1.0])) == "pelvis_low"  # 0.49 above the height at x = 0 is under ground at x = 2
    finally:
        search.close()


def _pillar_grid(xy: np.ndarray, top: float) -> HeightGrid:
    """Terrain at z = 1.0 with a 3 x 3-cell pillar of height `top` centred at `xy` (an object a hand can press)."""
    heights = np.full((60, 60), 1.0)
    i, j = int((xy[1] + 3.0) / 0.1), int((xy[0] + 3.0) / 0.1)
    heights[i - 1:i + 2, j - 1:j + 2] = top
    return HeightGrid(origin=(-3.0, -3.0), cell=0.1, heights=heights)


def _lowest_contact(search: BeamSearch, root: np.ndarray, bodies: set[int]) -> float:
    d = mujoco.MjData(search.sim.model)
    d.qpos[:] = qpos_from_pose(root, LQ)
    mujoco.mj_forward(search.sim.model, d)
    dists = [c.dist for c in d.contact[: d.ncon] if search.sim.model.geom_bodyid[c.geom1] in bodies
             or search.sim.model.geom_bodyid[c.geom2] in bodies]
    return min(dists)


def test_a_hand_pressing_the_ground_is_a_fall_a_foot_is_not() -> None:
    flat = _search(HeightGrid.flat((0.0, 0.0), 6.0, 0.1, z=1.0))
    d = mujoco.MjData(flat.sim.model)
    d.qpos[:] = qpos_from_pose(np.array([0.0, 0.0, 1.0 + STAND + 0.01]), LQ)
    mujoco.mj_kinematics(flat.sim.model, d)
    hand = int(flat.sim.body_ids[SKELETON.index("R_Hand")])
    hand_xy = d.xpos[hand, :2].copy()
    hand_z = float(d.xpos[hand, 2])
    flat.close()
    search = _search(_pillar_grid(hand_xy, hand_z))  # a pillar top level with the hand's origin: the hand is in it
    try:
        root = np.array([0.0, 0.0, 1.0 + STAND + 0.01])  # feet 1 cm above the terrain, pelvis 0.9 m above it
        depth = _lowest_contact(search, root, {hand})
        assert depth < -0.002
        # lift the body until the hand is 1 mm or 1 cm deep in the pillar
        light, deep = root + [0, 0, -depth - 0.001], root + [0, 0, -depth - 0.01]
        assert _reason(search, light) is None  # 1 mm: within the 2 mm allowance
        assert _reason(search, deep) == "body_contact"
        assert search.is_fallen(_state(search, deep)) and not search.is_fallen(_state(search, light))
    finally:
        search.close()
    # the same press with a foot: the soles 1 cm into raised ground, pelvis well above it, is standing
    ground = _search(HeightGrid.flat((0.0, 0.0), 6.0, 0.1, z=1.0))
    try:
        assert _reason(ground, np.array([0.0, 0.0, 1.0 + STAND - 0.01])) is None
    finally:
        ground.close()


def test_the_fall_height_itself_is_not_low() -> None:
    search = _search(HeightGrid.flat((0.0, 0.0), 4.0, 0.1, z=0.0))
    try:  # the legs are in the ground there: whatever it is, it is not a low pelvis
        assert _reason(search, np.array([0.0, 0.0, 0.5])) != "pelvis_low"
        assert _reason(search, np.array([0.0, 0.0, np.nextafter(0.5, 0.0)])) == "pelvis_low"
    finally:
        search.close()


def test_feet_pressing_a_heightfield_are_no_fall() -> None:
    """On a heightfield MuJoCo lists the body geom first in a contact (on the flat plane, the ground):
    the rule must find the non-ground geom either way."""
    search = _search(_pillar_grid(np.array([2.0, 2.0]), 1.5))  # terrain at 1.0, a pillar far away
    try:
        assert _lowest_contact(search, np.array([0.0, 0.0, 1.0 + STAND - 0.01]), set(search.sim.foot_body_ids.tolist())) < -0.005
        assert _reason(search, np.array([0.0, 0.0, 1.0 + STAND - 0.01])) is None
    finally:
        search.close()


def test_a_body_lying_on_the_flat_ground_is_a_fall_with_the_pelvis_up() -> None:
    """On its side with the raised arm pointing down into the plane, pelvis 0.55 m up: a body contact."""
    lq = LQ.copy()
    lq[0] = [np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0]  # 90 deg about x: the right side (-y) faces down
    search = _search(HeightGrid.flat((0.0, 0.0), 4.0, 0.1, z=0.0))
    try:
        d = mujoco.MjData(search.sim.model)
        d.qpos[:] = qpos_from_pose(np.array([0.0, 0.0, 0.55]), lq)
        mujoco.mj_forward(search.sim.model, d)
        assert fall_reason(search.sim, d, 0.0, 0.5) == "body_contact"
    finally:
        search.close()


def test_a_blown_up_state_is_a_fall() -> None:
    """A pelvis 3 m above the ground, one moving faster than 20 m/s, or a non-finite state is no
    pedestrian's (the physics diverged; a guarded run once flew a body 230 km): both fall tests call it
    a fall ("diverged"), so it is reset to the reference instead of written out."""
    from pacerplus.stages.simulate.runner import _fallen
    from pacerplus.stages.simulate.search import DIVERGED_HEIGHT, DIVERGED_SPEED, diverged

    search = _search(HeightGrid.flat((0.0, 0.0), 4.0, 0.1, z=0.0))
    m = search.sim.model
    flags = np.zeros(m.ngeom + 1, bool)
    ground, feet = flags.copy(), flags.copy()
    ground[search.sim.ground_geom_ids] = True
    feet[search.sim.foot_geom_ids] = True
    assert _reason(search, np.array([0.0, 0.0, STAND])) is None
    assert _reason(search, np.array([0.0, 0.0, STAND + DIVERGED_HEIGHT])) == "diverged"
    d = mujoco.MjData(m)
    d.qpos[:] = qpos_from_pose(np.array([0.0, 0.0, STAND]), LQ)
    assert not _fallen(m, d, 0.0, 0.5, ground, feet)
    d.qvel[0] = DIVERGED_SPEED + 1.0
    assert _fallen(m, d, 0.0, 0.5, ground, feet) and diverged(d.qpos, d.qvel, 0.0)
    d.qvel[0] = DIVERGED_SPEED - 1.0
    assert not _fallen(m, d, 0.0, 0.5, ground, feet)
    d.qpos[5] = np.nan
    assert _fallen(m, d, 0.0, 0.5, ground, feet)
