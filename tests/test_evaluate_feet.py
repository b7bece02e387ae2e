"""Foot points: lowest box corner height and sole-centre xy, against hand-computed values."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.body.skeleton import SKELETON, foot_box_corners
from pacerplus.body.feet import foot_points, foot_points_and_ground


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


def test_foot_ground_is_the_terrain_under_the_corners_not_under_the_sole_centre():
    grade = 1 / 12
    joints, rot = rest_clip(-np.degrees(np.arctan(grade))).fk()  # the left foot pitched toe up along a 1:12 ramp
    corners = foot_box_corners(joints, rot)[0, 0]  # L_Ankle box
    heel = corners[np.argmin(corners[:, 2])]
    xs = np.arange(-1.0, 1.0, 0.05) + 0.025
    ramp = HeightGrid(origin=(-1.0, -1.0), cell=0.05, heights=(heel[2] + grade * (xs - heel[0]))[None].repeat(40, 0))
    pts, ground = foot_points_and_ground(joints, rot, ramp.height_at)
    np.testing.assert_array_equal(pts, foot_points(joints, rot))
    clearance = pts[0, 0, 2] - ground[0, 0]
    assert clearance == pytest.approx(0.0, abs=1e-9)  # the sole lies on the ramp
    # the terrain under the sole centre is higher by the grade x the sole centre's run from the heel
    centre = pts[0, 0, 2] - ramp.height_at(pts[0, 0, :2])
    assert centre == pytest.approx(-grade * (pts[0, 0, 0] - heel[0]), abs=1e-9)
    assert centre < -0.006
    # level ground: the terrain under the sole centre; no orientations: under the foot point
    flat = HeightGrid(origin=(-1.0, -1.0), cell=0.05, heights=np.full((40, 40), 0.3))
    assert foot_points_and_ground(joints, rot, flat.height_at)[1][0, 0] == pytest.approx(0.3)
    level, under = foot_points_and_ground(joints, None, ramp.height_at)
    assert under[0, 0] == pytest.approx(ramp.height_at(level[0, 0, :2]))
