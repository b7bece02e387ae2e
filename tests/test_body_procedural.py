"""Procedural pedestrians: planted feet (FS), paths, speeds, stops, curbs, slopes, gestures, specs."""

import numpy as np
import pytest

from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.gestures import GESTURES, Gesture, gesture_mask
from pacerplus.motion.procedural import PedestrianSpec, Stop, generate
from pacerplus.core.rotations import to_scipy
from pacerplus.body.skeleton import SKELETON, centre_of_mass, foot_lowest_points

FOOT = ("L_Ankle", "L_Toe", "R_Ankle", "R_Toe")


def foot_points(clip):
    """Foot points as the evaluate stage defines them: xy = centre of each foot box's sole face,
    z = its lowest corner (with the bodies' world orientation)."""
    pos, quat = clip.fk()
    idx = SKELETON.indices(FOOT)
    low = foot_lowest_points(pos, quat)
    out = np.empty((clip.num_frames, 4, 3))
    for f, j in enumerate(idx):
        box = SKELETON.geoms[j]["box"]
        sole = np.array(box["pos"]) - [0.0, 0.0, box["size"][2]]
        out[:, f] = pos[:, j] + to_scipy(quat[:, j]).apply(sole)
    out[..., 2] = low[..., 2]
    return out


def foot_sliding_mm(clip, height=lambda xy: np.zeros(xy.shape[:-1])):
    """FS of docs/CONVENTIONS.md (mm/frame): horizontal step of feet within 2 cm of the terrain at t and t+1."""
    pts = foot_points(clip)
    contact = pts[..., 2] - height(pts[..., :2]) <= 0.02
    events = contact[:-1] & contact[1:]
    step = np.linalg.norm(np.diff(pts[..., :2], axis=0), axis=-1)
    return 1000 * step[events].mean(), int(events.sum())


def curb_grid(h=0.2, x_edge=3.0):
    cell = 0.02
    xs = -2 + (np.arange(500) + 0.5) * cell
    return HeightGrid(origin=(-2.0, -1.0), cell=cell, heights=np.where(xs > x_edge, h, 0.0)[None].repeat(100, 0))


@pytest.fixture(scope="module")
def walk():
    return generate(PedestrianSpec(path=[(0, 0), (5, 0), (7, 2)], speed=1.3, seed=4))


def test_walking_feet_do_not_slide(walk):
    jp = walk.joint_positions()
    fs, events = foot_sliding_mm(walk)
    print(f"\nFS of a procedural 1.3 m/s walk with a 45-degree turn: {fs:.2f} mm/frame over {events} contact events")
    assert fs < 5.0
    assert events > 0.4 * 4 * walk.num_frames  # feet are on the ground most of the time
    # and the feet really travel (a figure gliding without steps would not)
    assert np.linalg.norm(jp[-1, SKELETON.index("L_Ankle"), :2] - jp[0, SKELETON.index("L_Ankle"), :2]) > 5.0
    assert np.linalg.norm(walk.root_pos[-1, :2] - [7, 2]) < 0.15
    speed = np.linalg.norm(np.diff(walk.root_pos[:, :2], axis=0), axis=1) * walk.fps
    assert 1.1 < np.median(speed) < 1.5


def test_gait_alternates_feet_and_arms_swing(walk):
    pts = foot_points(walk)
    contact = pts[..., 2] <= 0.02
    left_down, right_down = contact[:, 0] | contact[:, 1], contact[:, 2] | contact[:, 3]
    assert (~left_down).sum() > 20 and (~right_down).sum() > 20  # each foot swings
    assert not np.any(~left_down & ~right_down)  # walking: never both feet in the air
    hand = walk.joint_positions()[:, SKELETON.index("L_Hand")] - walk.root_pos
    fwd = np.stack([np.cos(walk.heading()), np.sin(walk.heading())], 1)
    along = np.sum(hand[:, :2] * fwd, axis=1)
    assert along.max() - along.min() > 0.1  # arm swing


def test_running_has_flight_and_stop_and_go_stands_still():
    run = generate(PedestrianSpec(path=[(0, 0), (12, 0)], speed=3.0, seed=1, duration=3.0))
    pts = foot_points(run)
    airborne = ~(pts[..., 2] <= 0.02).any(axis=1)
    assert airborne.sum() > 5
    v = np.linalg.norm(np.diff(run.root_pos[:, :2], axis=0), axis=1) * run.fps
    assert v.mean() > 2.6
    fs, _ = foot_sliding_mm(run)
    assert fs < 5.0
    sg = generate(PedestrianSpec(path=[(0, 0), (6, 0)], speed=1.2, seed=2, stops=[Stop(1.0, 2.5)], duration=5.0))
    k0, k1 = int(2.6 * 30), int(3.4 * 30)
    jp = sg.joint_positions()
    assert np.abs(np.diff(jp[k0:k1, SKELETON.indices(FOOT)], axis=0)).max() < 1e-6
    assert sg.root_pos[-1, 0] > sg.root_pos[k1, 0] + 0.8  # walks on after the stop


def test_walking_off_from_standing_leans_out_before_the_first_step():
    """Gait initiation: after a stop both feet stay down while the body starts moving, and the
    first foot lifts only once the centre of mass would fall ahead of the stance foot (its capture
    point x + v / omega is past that foot's sole centre); a foot lifted at once (the generator
    before) left it behind, which no ankle torque can follow."""
    clip = generate(PedestrianSpec(path=[(0, 0), (20, 0)], speed=1.3, seed=0, stops=[Stop(3.0, 2.5)], duration=10.0))
    pos, quat = clip.fk()
    com = centre_of_mass(pos, quat)
    v_com = np.gradient(com[:, 0]) * clip.fps
    pts = foot_points(clip)
    down = pts[..., 2] <= 0.02
    v_root = np.gradient(clip.root_pos[:, 0]) * clip.fps
    t = clip.times - clip.t0
    start = int(np.flatnonzero((t > 5.0) & (v_root > 0.05))[0])  # the walk-off after the stop
    lift = start + int(np.flatnonzero(~down[start:].all(axis=1))[0])
    assert (lift - start) / clip.fps >= 0.3  # double support while the body gets going
    stance = 2 if down[lift, 2:].all() else 0  # heel body of the foot that stays down
    omega = np.sqrt(9.81 / com[lift, 2])
    assert com[lift, 0] + v_com[lift] / omega > pts[lift, stance, 0] + 0.05


def test_running_reference_is_ballistic_in_flight():
    """No force acts in a run's flight: the body's centre of mass falls at ~g and keeps its
    horizontal velocity; in stance the legs carry more than the body weight (walking is left as it was)."""
    run = generate(PedestrianSpec(path=[(0, 0), (30, 0)], speed=2.5, seed=0, duration=4.0))
    pos, quat = run.fk()
    com = centre_of_mass(pos, quat)
    acc = (com[2:] - 2 * com[1:-1] + com[:-2]) * run.fps**2
    pts = foot_points(run)[1:-1]
    airborne = ~(pts[..., 2] <= 0.02).any(axis=1)
    supported = (pts[..., 2] <= 0.0).any(axis=1)
    assert airborne.sum() >= 10
    assert -16.0 < acc[airborne, 2].mean() < -7.0  # ~ -9.81 m/s^2 (the 30 Hz difference blurs the edges)
    assert np.abs(acc[airborne, :2]).max() < 1.0  # no horizontal push without a foot on the ground
    assert acc[supported, 2].mean() > 1.0  # stance: ground force above the body weight
    # the speed stays the plan's, and the feet stay planted
    assert abs(np.linalg.norm(np.diff(com[:, :2], axis=0), axis=1).mean() * run.fps - 2.5) < 0.05
    assert foot_sliding_mm(run)[0] < 5.0


def test_standing_spec_stays_put():
    clip = generate(PedestrianSpec(path=[(1.0, 2.0)], speed=0.0, seed=0, duration=2.0, heading=1.0))
    assert clip.num_frames == 61
    assert np.allclose(clip.root_pos[:, :2], [1.0, 2.0], atol=0.02)
    assert np.isclose(clip.heading()[0], 1.0, atol=0.05)


@pytest.mark.parametrize("curb,speed", [(0.2, 1.3), (-0.2, 1.5)])
def test_curb_20cm_feet_stay_on_the_terrain(curb, speed):
    grid = curb_grid(curb)
    clip = generate(PedestrianSpec(path=[(0, 0), (6, 0)], speed=speed, seed=3), terrain=grid)
    pos, quat = clip.fk()
    low = foot_lowest_points(pos, quat)
    clearance = low[..., 2] - grid.height_at(low[..., :2])
    assert clearance.min() > -0.01  # no foot goes into the curb or the ground
    fs, _ = foot_sliding_mm(clip, grid.height_at)
    print(f"\nFS over a {100 * curb:+.0f} cm curb at {speed} m/s: {fs:.2f} mm/frame")
    assert fs < 5.0
    # ends standing on top of the curb, both feet planted on it
    assert np.all(np.abs(clearance[-1]) < 0.01) and np.all(low[-1, :, 0] > 3.0)
    pelvis_h = clip.root_pos[:, 2] - grid.height_at(clip.root_pos[:, :2])
    assert pelvis_h.min() > 0.5  # (above the local terrain: lower while the pelvis crosses the edge)


def test_slope_feet_follow_the_ground():
    cell = 0.05
    xs = -2 + (np.arange(200) + 0.5) * cell
    grid = HeightGrid(origin=(-2.0, -2.0), cell=cell, heights=np.tile(0.1 * xs, (80, 1)))  # 10 % uphill
    clip = generate(PedestrianSpec(path=[(0, 0), (5, 0)], speed=1.2, seed=5), terrain=grid)
    pos, quat = clip.fk()
    low = foot_lowest_points(pos, quat)
    clearance = low[..., 2] - grid.height_at(low[..., :2])
    assert clearance.min() > -0.015
    assert np.abs(clearance[-1]).max() < 0.02
    assert clip.root_pos[-1, 2] - clip.root_pos[0, 2] > 0.4  # climbed


def test_same_seed_same_clip_other_seed_other_person():
    spec = dict(path=[(0, 0), (3, 0)], speed=1.3, duration=2.0)
    a = generate(PedestrianSpec(**spec, seed=7))
    b = generate(PedestrianSpec(**spec, seed=7))
    c = generate(PedestrianSpec(**spec, seed=8))
    assert np.array_equal(a.local_quat, b.local_quat) and np.array_equal(a.root_pos, b.root_pos)
    assert a.meta["style"] != c.meta["style"]
    assert np.abs(a.joint_positions() - c.joint_positions()).max() > 0.02


@pytest.fixture(scope="module")
def base_walk():
    return PedestrianSpec(path=[(0, 0), (4, 0)], speed=1.3, seed=11, duration=3.0)


def _with(spec, *gestures):
    return PedestrianSpec(**{**spec.__dict__, "gestures": list(gestures)})


def test_wave_replaces_only_masked_joints_inside_window(base_walk):
    plain = generate(base_walk)
    g = Gesture("wave_right", 1.0, 2.5, blend=0.3)
    waved = generate(_with(base_walk, g))
    mask = gesture_mask(g)
    assert set(np.flatnonzero(mask)) == set(SKELETON.parts["right_arm"])
    t = waved.times
    outside = (t < 1.0) | (t > 2.5)
    assert np.array_equal(waved.local_quat[outside], plain.local_quat[outside])
    assert np.array_equal(waved.local_quat[:, ~mask], plain.local_quat[:, ~mask])
    jp = waved.joint_positions()
    mid = (t > 1.4) & (t < 2.1)
    hand = jp[mid, SKELETON.index("R_Hand"), 2]
    head = jp[mid, SKELETON.index("Head"), 2]
    assert np.all(hand > head)  # hand raised above the head
    lateral = jp[mid, SKELETON.index("R_Hand"), 1] - jp[mid, SKELETON.index("R_Elbow"), 1]
    assert lateral.max() - lateral.min() > 0.08  # waving side to side


def _rel(jp, a, b):
    return np.linalg.norm(jp[:, SKELETON.index(a)] - jp[:, SKELETON.index(b)], axis=-1)


def test_each_gesture_reaches_its_pose(base_walk):
    checks = {
        "phone_call": lambda jp, c: _rel(jp, "R_Wrist", "Head").max() < 0.16,
        "point_right": lambda jp, c: _rel(jp, "R_Wrist", "R_Shoulder").min() > 0.45
        and np.all(jp[:, SKELETON.index("R_Wrist"), 2] > jp[:, SKELETON.index("R_Shoulder"), 2] - 0.05),
        "carry_bag_left": lambda jp, c: np.all(jp[:, SKELETON.index("L_Wrist"), 2] < jp[:, 0, 2] + 0.03),
        "hands_in_pockets": lambda jp, c: max(_rel(jp, "L_Wrist", "L_Hip").max(), _rel(jp, "R_Wrist", "R_Hip").max()) < 0.2,
        "check_phone": lambda jp, c: _rel(jp, "L_Wrist", "R_Wrist").max() < 0.2
        and np.all(to_scipy(c.joint_rotations()[:, SKELETON.index("Head")]).apply([1.0, 0, 0])[:, 2] < -0.3),
        "look_around": lambda jp, c: np.ptp(
            np.unwrap(np.arctan2(*to_scipy(c.joint_rotations()[:, SKELETON.index("Head")]).apply([1.0, 0, 0])[:, 1::-1].T))
            - c.heading()
        ) > np.deg2rad(60),
    }
    for name, check in checks.items():
        clip = generate(_with(base_walk, Gesture(name, 0.0, 3.0, blend=0.01, params={"period": 2.0})))
        window = clip.slice(15, 75)  # fully blended in
        assert check(window.joint_positions(), window), name
    assert {"wave_left", "wave_right", "phone_call", "point", "look_around", "carry_bag", "hands_in_pockets", "check_phone"} <= set(GESTURES)


def test_spec_from_yaml_and_bad_input(tmp_path):
    p = tmp_path / "ped.yaml"
    p.write_text(
        "path: [[0, 0], [3, 0]]\nspeed: 1.0\nseed: 3\nduration: 1.0\n"
        "gestures:\n  - {name: wave_left, t0: 0.2, t1: 0.8}\nstops: [{t: 0.5, duration: 0.2}]\n"
    )
    spec = PedestrianSpec.from_yaml(p)
    assert spec.gestures[0].name == "wave_left" and spec.stops[0].duration == 0.2
    assert generate(spec).num_frames == 31
    p.write_text("path: [[0, 0]]\ngestures: [{name: juggle, t0: 0, t1: 1}]\n")
    with pytest.raises(InputError, match="juggle"):
        PedestrianSpec.from_yaml(p)
    p.write_text("speed: 1.0\n")
    with pytest.raises(InputError, match="path"):
        PedestrianSpec.from_yaml(p)


def test_hinge_targets_stay_continuous_and_inside_the_limits(walk):
    """What the simulator's PD targets will be: no Euler flips, no hip twist in a U-turn."""
    from pacerplus.body.humanoid import local_quat_to_hinges

    lim = np.deg2rad(np.array([SKELETON.limits_deg(j) for j in range(1, 24)])).reshape(69, 2)
    uturn = generate(PedestrianSpec(path=[(0, 0), (3, 0), (3, 0.4), (0, 0.4)], speed=1.2, seed=1))
    for clip in (walk, uturn):
        h = local_quat_to_hinges(clip.local_quat)
        assert np.degrees(np.abs(np.diff(h, axis=0))).max() < 45.0
        assert np.degrees(np.maximum(lim[:, 0] - h, h - lim[:, 1])).max() < 1.0
    assert np.linalg.norm(uturn.root_pos[-1, :2] - [0, 0.4]) < 0.15
    assert abs(np.angle(np.exp(1j * (uturn.heading()[-1] - np.pi)))) < 0.3  # turned round
