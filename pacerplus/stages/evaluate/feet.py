"""Foot points for FS, FL and Float: one per foot body (ankle and toe, order FOOT_JOINTS).

Each foot body is the skeleton's box geom. With the body's world orientation known, a foot
point's z is the height of the box's lowest corner and its xy the centre of the box's sole face
(a fixed point, so a flat foot rocking between corners does not count as sliding). Without
orientations (keypoint labels) the foot is taken as level: z = joint z + the box's bottom at
rest, xy = the joint's.
"""

from __future__ import annotations

import itertools

import numpy as np

from pacerplus.pipeline.rotations import to_scipy
from pacerplus.pipeline.skeleton import SKELETON

FOOT_JOINTS = ("L_Ankle", "L_Toe", "R_Ankle", "R_Toe")
FOOT_INDEX = SKELETON.indices(FOOT_JOINTS)
_SIGNS = np.array(list(itertools.product((-1.0, 1.0), repeat=3)))  # the 8 box corners


def foot_boxes() -> tuple[np.ndarray, np.ndarray]:
    """Box centres and half-sizes [4, 3] in each foot body's own frame (m)."""
    boxes = [SKELETON.geoms[j]["box"] for j in FOOT_INDEX]
    return np.array([b["pos"] for b in boxes], float), np.array([b["size"] for b in boxes], float)


def foot_points(joints: np.ndarray, rot: np.ndarray | None = None) -> np.ndarray:
    """[T, 4, 3] foot points from world joint positions [T, 24, 3] (and orientations [T, 24, 4] wxyz)."""
    centre, half = foot_boxes()
    pos = joints[:, FOOT_INDEX]
    if rot is None:
        out = pos.copy()
        out[..., 2] += centre[:, 2] - half[:, 2]
        return out
    out = np.empty_like(pos)
    for f, j in enumerate(FOOT_INDEX):
        r = to_scipy(rot[:, j])
        sole = centre[f] - np.array([0.0, 0.0, half[f, 2]])
        out[:, f] = pos[:, f] + r.apply(sole)
        lowest = np.min([(pos[:, f] + r.apply(centre[f] + s * half[f]))[:, 2] for s in _SIGNS], axis=0)
        out[:, f, 2] = lowest
    return out
