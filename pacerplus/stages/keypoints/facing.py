"""Left/right disambiguation from the 3D box heading.

Keypoint models confuse a person seen from the front with one seen from the back when the face
gives no cue (distant pedestrians, the synthetic capsule humanoid): left and right swap. The 3D
box track knows which way the pedestrian faces, so the expected image side of the person's left
is known: where the detected left side lies on the other side (and the view is not side-on),
the landmarks are relabelled left <-> right and the 3D landmarks mirrored in depth (the model's
back-view body reflected through the image plane is the front-view body).
"""

from __future__ import annotations

import numpy as np

# Below this |expected left-right image offset| / (box width) the view is side-on: keep as is.
SIDE_ON = 0.15
LEFT_RIGHT_PAIRS = (("left_shoulder", "right_shoulder"), ("left_hip", "right_hip"))


def mirror_index(names: tuple[str, ...]) -> np.ndarray:
    """[L] index of each landmark's left/right counterpart (itself for centre landmarks)."""
    index = {n: i for i, n in enumerate(names)}
    out = np.arange(len(names))
    for i, n in enumerate(names):
        for a, b in (("left", "right"), ("right", "left")):
            if n.startswith(a + "_") and (b + n[len(a):]) in index:
                out[i] = index[b + n[len(a):]]
    return out


def project(points_world: np.ndarray, world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray,
            intrinsic: np.ndarray) -> np.ndarray:
    """Pinhole pixels [N, 2] of world points [N, 3] (Waymo camera frame, no distortion)."""
    camera_from_world = np.linalg.inv(world_from_vehicle @ vehicle_from_camera)
    p = np.c_[points_world, np.ones(len(points_world))] @ camera_from_world.T
    f_u, f_v, c_u, c_v = intrinsic[:4]
    x = np.maximum(p[:, 0], 1e-6)
    return np.stack([c_u - f_u * p[:, 1] / x, c_v - f_v * p[:, 2] / x], axis=-1)


def expected_left_offset(centre: np.ndarray, heading: float, world_from_vehicle: np.ndarray,
                         vehicle_from_camera: np.ndarray, intrinsic: np.ndarray, half_width: float = 0.2) -> float:
    """Image u of the person's left side minus its right side (px), from the box heading."""
    left = np.array([-np.sin(heading), np.cos(heading), 0.0]) * half_width
    uv = project(np.stack([centre + left, centre - left]), world_from_vehicle, vehicle_from_camera, intrinsic)
    return float(uv[0, 0] - uv[1, 0])


def detected_left_offset(landmarks_uv: np.ndarray, landmarks_conf: np.ndarray, names: tuple[str, ...]) -> float:
    """Confidence-weighted image u of the detected left shoulder/hip minus the right ones (px)."""
    index = {n: i for i, n in enumerate(names)}
    num, den = 0.0, 0.0
    for a, b in LEFT_RIGHT_PAIRS:
        ia, ib = index[a], index[b]
        w = float(min(landmarks_conf[ia], landmarks_conf[ib]))
        num += w * float(landmarks_uv[ia, 0] - landmarks_uv[ib, 0])
        den += w
    return num / den if den > 0 else 0.0


def needs_swap(expected: float, detected: float, box_width: float) -> bool:
    """The detected left side is on the wrong side of the image, in a view that is not side-on."""
    return abs(expected) > SIDE_ON * max(box_width, 1.0) and expected * detected < 0


def swap_left_right(uv: np.ndarray, conf: np.ndarray, xyz: np.ndarray | None, mirror: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Relabel landmarks left <-> right; 3D landmarks also mirrored in depth (z -> -z)."""
    new_xyz = None
    if xyz is not None:
        new_xyz = xyz[mirror].copy()
        new_xyz[:, 2] *= -1.0
    return uv[mirror], conf[mirror], new_xyz
