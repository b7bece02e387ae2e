"""Two-bone IK: reaches the target, bends the right way, batched == single."""

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.motion.ik import ARMS, LEGS, solve_two_bone, solve_two_bone_batch


def test_leg_reaches_target_with_knee_forward():
    chain = LEGS["L"]
    parent = Rotation.from_euler("z", 0.4)
    target = np.array([0.1, 0.05, -0.65])
    first, mid, residual = solve_two_bone(chain, np.zeros(3), parent, target, pole=np.array([1.0, 0, 0]))
    world_first = parent * first
    knee = world_first.apply(chain.upper)
    ankle = knee + (world_first * mid).apply(chain.lower)
    assert residual == 0 and np.allclose(ankle, target, atol=1e-9)
    assert knee[0] > 0.5 * target[0] + 0.02  # the knee points forward of the hip-ankle line
    assert mid.as_rotvec()[1] > 0  # knee flexion about +y


def test_out_of_reach_stays_straight_and_batch_matches_single():
    chain = LEGS["R"]
    _, mid, residual = solve_two_bone(chain, np.zeros(3), Rotation.identity(), np.array([0, 0, -2.0]), np.array([1.0, 0, 0]))
    assert residual > 1.0 and np.isclose(mid.magnitude(), 0.0)  # no hyperextension
    rng = np.random.default_rng(0)
    for chain in (LEGS["L"], ARMS["R"]):
        T = 20
        parent = Rotation.random(T, random_state=2)
        start = rng.normal(size=(T, 3))
        target = start + rng.normal(scale=0.3, size=(T, 3))
        pole = rng.normal(size=(T, 3))
        f, m, r = solve_two_bone_batch(chain, start, parent, target, pole)
        for k in range(T):
            f1, m1, r1 = solve_two_bone(chain, start[k], parent[k], target[k], pole[k])
            assert (f1.inv() * f[k]).magnitude() < 1e-6 and (m1.inv() * m[k]).magnitude() < 1e-9
            assert np.isclose(r1, r[k])
