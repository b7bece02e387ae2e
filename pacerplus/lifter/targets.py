"""The lifter as pose3d's IK target: keypoints.npz + calibration -> world-oriented joint vectors.

`lifter_targets` mirrors pose3d's `world_targets` (BlazePose's joints3d) and `hmr_targets`: the
lifter's model-frame outputs are turned into the world by the same `world_from_model` rotation
(box centre ray, camera extrinsic, ego pose) that turns BlazePose's joints3d there, because the
lifter's model frame is BlazePose's (pacerplus/lifter/geometry.py).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.rotations import from_matrix
from pacerplus.lifter.geometry import box_centre
from pacerplus.lifter.runtime import Lifter, lift_keypoints
from pacerplus.stages.pose3d.camera import world_from_model


def lifter_targets(kp: dict[str, np.ndarray], cameras: dict[int, dict[str, Any]], world_from_vehicle: dict[int, np.ndarray],
                   lifter: Lifter) -> tuple[np.ndarray, np.ndarray]:
    """[F, 24, 3] pelvis-relative world-oriented joint vectors (as `world_targets`) and [F, 24, 4]
    wxyz joint rotations with the pelvis's in the world and the others parent-relative (as
    `hmr_targets`' initial pose); NaN where the frame has no view or no ego pose.
    `kp`: keypoints.npz arrays (frame_index, camera, uv, conf, box); `cameras`: camera name ->
    cameras.json entry (intrinsic_vector, vehicle_from_camera); `world_from_vehicle`: frame index -> [4, 4]."""
    F, J = len(kp["camera"]), SKELETON.num_joints
    intrinsics = {int(name): np.asarray(c["intrinsic_vector"], float) for name, c in cameras.items()}
    pos, rot = lift_keypoints(kp, intrinsics, lifter)
    out = np.full((F, J, 3), np.nan)
    quats = np.full((F, J, 4), np.nan)
    centres = box_centre(kp["box"])
    for f in range(F):
        cam, fi = int(kp["camera"][f]), int(kp["frame_index"][f])
        if cam < 0 or fi not in world_from_vehicle or not np.isfinite(pos[f]).all():
            continue
        c = cameras[cam]
        w = world_from_model(centres[f], np.asarray(c["intrinsic_vector"], float), np.asarray(c["vehicle_from_camera"], float),
                             world_from_vehicle[fi])
        out[f] = pos[f] @ w.T
        r = rot[f].copy()
        r[0] = w @ r[0]
        quats[f] = from_matrix(r)
    return out, quats
