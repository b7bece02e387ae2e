"""Foot points: lowest box corner height and sole-centre xy, against hand-computed values."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.pipeline.motion.clip import MotionClip
from pacerplus.pipeline.skeleton import SKELETON
from pacerplus.stages.evaluate.feet import foot_points


def rest_clip(ankle_pitch_deg: float = 0.0) -> MotionClip:
    lq = np.zeros((1, 24, 4))
    lq[..., 0] = 1.0
    q = Rotation.from_euler("y", ankle_pitch_deg, degrees=True).as_quat()  # xyzw
    lq[0, SKELETON.index("L_Ankle")] = [q[3], q[0], q[1], q[2]]
    return MotionClip(np.array([[0.0, 0.0, 1.0]]), lq)


def test_level_foot_point_is_the_box_bottom_with_or_without_orientation():
    clip = rest_clip()
    joints, rot = clip.fk()
    with_rot, without = foot_points(joints, rot), foot_points(joints)
    ankle = joints[0, SKELETON.index("L_Ankle")]
    # L_Ankle box: pos z -0.0287, half height 0.0224 -> bottom 0.0511 below the joint
    assert with_rot[0, 0, 2] == pytest.approx(ankle[2] - 0.0511)
    assert without[0, 0, 2] == pytest.approx(ankle[2] - 0.0511)
    # sole centre xy = joint xy + box centre xy (0.0606, 0.0170) when level and facing +x
    assert with_rot[0, 0, :2] == pytest.approx(ankle[:2] + [0.0606, 0.0170])


def test_pitched_foot_lowest_corner():
    joints, rot = rest_clip(30.0).fk()
    ankle = joints[0, SKELETON.index("L_Ankle")]
    # corner (x 0.0606+0.0891, z -0.0287-0.0224) rotated 30 deg about y: z' = -x sin + z cos
    expected = -(0.0606 + 0.0891) * 0.5 + (-0.0511) * np.cos(np.pi / 6)
    assert foot_points(joints, rot)[0, 0, 2] == pytest.approx(ankle[2] + expected)
