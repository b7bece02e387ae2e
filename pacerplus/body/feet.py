"""Foot geometry and the contact test: one foot point per foot body (ankle and toe, order FOOT_JOINTS).

Shared by the simulate stage (its search's foot-slide cost, the tracking target) and the evaluate
stage (FS, FL, Float).

Each foot body is the skeleton's box geom. With the body's world orientation known, a foot
point's z is the height of the box's lowest corner and its xy the centre of the box's sole face
(a fixed point, so a flat foot rocking between corners does not count as sliding). Without
orientations (keypoint labels) the foot is taken as level: z = joint z + the box's bottom at
rest, xy = the joint's.

`foot_points_and_ground` also gives the ground level that a foot point's z is measured against
(contact for FS, FL, Float): with orientations, the level at which z minus it is the smallest
clearance of the box's corners over the terrain under each corner, not the terrain under the
sole centre.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from pacerplus.core.rotations import to_scipy
from pacerplus.core.settings import RunSettings
from pacerplus.body.skeleton import FOOT_JOINT_NAMES, SKELETON, foot_box_corners

FOOT_JOINTS = tuple(FOOT_JOINT_NAMES)
FOOT_INDEX = SKELETON.indices(FOOT_JOINTS)
CONTACT_HEIGHT = RunSettings.contact_height  # m: the default of config run.contact_height (one threshold)


def foot_heights(foot_points: np.ndarray, ground: np.ndarray) -> np.ndarray:
    """[T, F] height (m) of each foot's lowest point above the terrain below it."""
    return foot_points[..., 2] - ground


def foot_contact(foot_points: np.ndarray, ground: np.ndarray, contact_height: float = CONTACT_HEIGHT) -> np.ndarray:
    """[T, F] bool: the foot's lowest point is within `contact_height` of the terrain (or below it)."""
    return foot_heights(foot_points, ground) <= contact_height


def foot_boxes() -> tuple[np.ndarray, np.ndarray]:
    """Box centres and half-sizes [4, 3] in each foot body's own frame (m)."""
    boxes = [SKELETON.geoms[j]["box"] for j in FOOT_INDEX]
    return np.array([b["pos"] for b in boxes], float), np.array([b["size"] for b in boxes], float)


def foot_points(joints: np.ndarray, rot: np.ndarray | None = None) -> np.ndarray:
    """[T, 4, 3] foot points from world joint positions [T, 24, 3] (and orientations [T, 24, 4] wxyz)."""
    return _points(joints, rot, None if rot is None else foot_box_corners(joints, rot))


def foot_points_and_ground(
    joints: np.ndarray, rot: np.ndarray | None, height_at: Callable[[np.ndarray], np.ndarray]
) -> tuple[np.ndarray, np.ndarray]:
    """`foot_points(joints, rot)` [T, 4, 3] and the ground level under each [T, 4], from the
    terrain's `height_at(xy [..., 2]) -> [...]`.

    With orientations the ground level is the foot point's z minus the smallest clearance of the
    box's corners over the terrain under each corner, so that z - ground is that clearance. The
    terrain under the sole centre would put a foot lying flat on a slope into the ground: on a 1:12
    ramp its lowest (downhill) corner is ~7 mm below the terrain level under the sole centre
    (benchmark ramp: FL 5.1 -> 1.9 mm, its ground truth's 4.2 -> 1.1). On level ground both are the
    same. Without orientations the foot is level: the terrain under the foot point.
    """
    if rot is None:
        pts = foot_points(joints)
        return pts, height_at(pts[..., :2])
    corners = foot_box_corners(joints, rot)  # [T, 4, 8, 3]
    pts = _points(joints, rot, corners)
    clearance = (corners[..., 2] - height_at(corners[..., :2])).min(axis=-1)
    return pts, pts[..., 2] - clearance


def _points(joints: np.ndarray, rot: np.ndarray | None, corners: np.ndarray | None) -> np.ndarray:
    """Foot points given the foot boxes' world corners [T, 4, 8, 3] (None without orientations)."""
    centre, half = foot_boxes()
    pos = joints[:, FOOT_INDEX]
    if corners is None:
        out = pos.copy()
        out[..., 2] += centre[:, 2] - half[:, 2]
        return out
    out = np.empty_like(pos)
    for f, j in enumerate(FOOT_INDEX):
        sole = centre[f] - np.array([0.0, 0.0, half[f, 2]])
        out[:, f] = pos[:, f] + to_scipy(rot[:, j]).apply(sole)
    out[..., 2] = corners[..., 2].min(axis=-1)  # exactly the lowest corner
    return out
