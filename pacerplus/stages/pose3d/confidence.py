"""Confidence that knows the LiDAR: which joints the returns on the pedestrian support.

Rule (docs/stages/pose3d.md, "Confidence from the LiDAR"): in a frame, a joint is supported when at
least `points` returns lie within `distance` of the surface of the fitted body, with their nearest
shape one of the two meeting at the joint (the joint's own shape, which hangs from it, and its
parent's, which ends at it: a knee is supported by returns on the thigh or the shin). pose3d gives
a supported joint whose keypoint confidence is lower `pose3d.lidar_confidence`, so the masks stage
trusts legs the LiDAR sees where the cameras do not (behind a low wall, a car's bonnet).
"""

from __future__ import annotations

import numpy as np

from pacerplus.body.skeleton import Skeleton
from pacerplus.core.rotations import to_rotvec
from pacerplus.stages.pose3d.ik import FittedPose, LidarEvidence
from pacerplus.stages.pose3d.surface import capsule_ends, capsules, fk_rotations, surface_distance


def lidar_supported(fitted: FittedPose, lidar: LidarEvidence, skeleton: Skeleton, points: int, distance: float) -> np.ndarray:
    """[F, 24] bool: joints with >= `points` returns within `distance` (m) of the surface of the
    shapes meeting at them (module docstring), on the fitted pose placed at anchor + offset."""
    import torch

    F, J = fitted.local_quat.shape[:2]
    counts = np.zeros((F, J), int)
    if len(lidar.xyz) == 0:
        return counts >= max(points, 1)
    with torch.no_grad():
        rv = torch.tensor(to_rotvec(fitted.local_quat), dtype=torch.float64)
        pos, rot = fk_rotations(rv, torch.tensor(skeleton.offsets, dtype=torch.float64), skeleton.parents)
        row = torch.tensor(np.asarray(lidar.row, int), dtype=torch.long)
        place = np.nan_to_num(lidar.anchor) + fitted.offset
        local = torch.tensor(np.asarray(lidar.xyz, float) - place[np.asarray(lidar.row, int)], dtype=torch.float64)
        caps = capsules(skeleton)
        wa, wb = capsule_ends(pos, rot, caps)
        d, shape = surface_distance(local, wa[row], wb[row], caps)
    near = np.abs(d.numpy()) <= distance
    rows, shapes = np.asarray(lidar.row, int)[near], shape.numpy()[near]
    np.add.at(counts, (rows, shapes), 1)  # a return on joint j's own shape supports j ...
    parent_of = np.asarray(skeleton.parents)
    for j in range(J):  # ... and every child whose parent's shape it is on
        for c in np.flatnonzero(parent_of == j):
            counts[:, c] += np.bincount(rows[shapes == j], minlength=F)[:F]
    return counts >= points
