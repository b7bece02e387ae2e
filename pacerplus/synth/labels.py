"""Waymo-style labels from the posed scene: 3D boxes, 2D boxes, keypoints and joint visibility.

Visibility comes from the renderer's segmentation: a joint is visible in a camera when it projects
inside the image and the segmentation around its pixel shows a shape of that joint's own body
part (its body, parent or children), so occlusion by cars, other people or the pedestrian's own
torso is caught. Head surface keypoints (nose, forehead) also need to face the camera.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.core.rotations import quat_apply, yaw_of
from pacerplus.body.skeleton import SKELETON
from pacerplus.synth.sensors import project

# Waymo keypoint type -> (skeleton joint, offset in that joint's frame, is a surface point)
KEYPOINTS: dict[int, tuple[str, tuple[float, float, float], bool]] = {
    1: ("Head", (0.105, 0.0, -0.015), True),  # NOSE
    5: ("L_Shoulder", (0, 0, 0), False), 6: ("L_Elbow", (0, 0, 0), False), 7: ("L_Wrist", (0, 0, 0), False),
    8: ("L_Hip", (0, 0, 0), False), 9: ("L_Knee", (0, 0, 0), False), 10: ("L_Ankle", (0, 0, 0), False),
    13: ("R_Shoulder", (0, 0, 0), False), 14: ("R_Elbow", (0, 0, 0), False), 15: ("R_Wrist", (0, 0, 0), False),
    16: ("R_Hip", (0, 0, 0), False), 17: ("R_Knee", (0, 0, 0), False), 18: ("R_Ankle", (0, 0, 0), False),
    19: ("Head", (0.085, 0.0, 0.06), True),  # FOREHEAD
    20: ("Head", (0, 0, 0), False),  # HEAD_CENTER
}
KEYPOINT_TYPES = np.array(sorted(KEYPOINTS), dtype=int)
MIN_BOX_PIXELS = 20  # a pedestrian covering fewer pixels gets no camera box


def keypoints_world(joint_pos: np.ndarray, joint_rot: np.ndarray, head_scale: float = 1.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Waymo keypoints [K, 3] (world), their joint index [K] and outward normal [K, 3] (0 = inner).

    `head_scale`: the head's size relative to the mean skeleton's (surface points move with it)."""
    pts, jidx, normals = [], [], []
    for t in KEYPOINT_TYPES:
        joint, offset, surface = KEYPOINTS[int(t)]
        j = SKELETON.index(joint)
        off = quat_apply(joint_rot[j], np.asarray(offset, float) * head_scale)
        pts.append(joint_pos[j] + off)
        jidx.append(j)
        normals.append(off / np.linalg.norm(off) if surface else np.zeros(3))
    return np.array(pts), np.array(jidx), np.array(normals)


def _geom_support(model: mujoco.MjModel, data: mujoco.MjData, g: int, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre projections [3] and half-extents [3] of geom g along the rows of `axes`."""
    c = data.geom_xpos[g]
    rot = data.geom_xmat[g].reshape(3, 3)
    size = model.geom_size[g]
    local = axes @ rot  # each axis in the geom frame
    gtype = model.geom_type[g]
    if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        half = np.full(3, size[0])
    elif gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        half = np.abs(local[:, 2]) * size[1] + size[0]
    elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
        half = np.abs(local) @ size
    elif gtype == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        half = np.sqrt((local ** 2) @ (size ** 2))
    else:
        raise ValueError(f"geom {g}: unsupported type {gtype} for pedestrian boxes")
    return axes @ c, half


@dataclass
class Box3D:
    centre: np.ndarray  # [3] world
    size: np.ndarray  # [3] length (along heading), width, height
    heading: float  # world yaw (rad)

    def corners(self) -> np.ndarray:
        """[8, 3] world corners."""
        c, s = np.cos(self.heading), np.sin(self.heading)
        axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return self.centre + (signs * self.size / 2) @ axes


def pedestrian_box(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, pelvis_quat: np.ndarray) -> Box3D:
    """The tightest heading-aligned box around all of a pedestrian's shapes (exact support functions)."""
    heading = float(yaw_of(pelvis_quat))
    c, s = np.cos(heading), np.sin(heading)
    axes = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in geoms:
        centre, half = _geom_support(model, data, int(g), axes)
        lo, hi = np.minimum(lo, centre - half), np.maximum(hi, centre + half)
    return Box3D(centre=((lo + hi) / 2) @ axes, size=hi - lo, heading=heading)


def mask_box(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(centre uv, size uv) of the tight pixel box around a boolean mask [H, W], None if too small."""
    return pixel_box(*np.nonzero(mask))


def pixel_box(rows: np.ndarray, cols: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(centre uv, size uv) of the tight pixel box around pixels (rows, cols), None if too few."""
    if len(rows) < MIN_BOX_PIXELS:
        return None
    u0, u1, v0, v1 = cols.min(), cols.max() + 1, rows.min(), rows.max() + 1
    return np.array([(u0 + u1) / 2, (v0 + v1) / 2], float), np.array([u1 - u0, v1 - v0], float)


def part_neighbours() -> list[set[int]]:
    """For each joint: itself, its parent and its children (the shapes that meet at the joint)."""
    out = []
    for j in range(SKELETON.num_joints):
        near = {j, *SKELETON.children(j)}
        if SKELETON.parents[j] >= 0:
            near.add(int(SKELETON.parents[j]))
        out.append(near)
    return out


NEIGHBOURS = part_neighbours()
# NEIGHBOUR_MASK[j, k + 1]: joint k's shape counts for joint j (column 0: no shape of this pedestrian)
NEIGHBOUR_MASK = np.zeros((SKELETON.num_joints, SKELETON.num_joints + 1), bool)
for _j, _near in enumerate(NEIGHBOURS):
    NEIGHBOUR_MASK[_j, [k + 1 for k in _near]] = True


def point_visibility(uv: np.ndarray, in_front: np.ndarray, joint_idx: np.ndarray, seg_joint: np.ndarray,
                     window: int = 1, image_shape: tuple[int, int] | None = None,
                     offset: tuple[int, int] = (0, 0)) -> np.ndarray:
    """[N] bool: projected inside the image and the segmentation near `uv` shows one of the joint's parts.

    seg_joint [h, w] holds, per pixel, the joint index of this pedestrian's shape seen there (-1 else);
    it may be a crop of the image (`image_shape` (H, W), default its own shape) whose first pixel is
    at image (row, col) `offset`, as long as no pixel of the pedestrian lies outside the crop.
    """
    h, w = image_shape if image_shape is not None else seg_joint.shape
    r0, c0 = offset
    out = np.zeros(len(uv), bool)
    for i, ((u, v), front, j) in enumerate(zip(uv, in_front, joint_idx)):
        if not front or not (0 <= u < w and 0 <= v < h):
            continue
        row, col = int(np.floor(v)) - r0, int(np.floor(u)) - c0
        patch = seg_joint[max(row - window, 0): max(row + window + 1, 0), max(col - window, 0): max(col + window + 1, 0)]
        out[i] = bool(NEIGHBOUR_MASK[int(j), patch + 1].any())
    return out


def camera_points(points_world: np.ndarray, world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray) -> np.ndarray:
    """World points [N, 3] in the Waymo camera frame."""
    camera_from_world = np.linalg.inv(world_from_vehicle @ vehicle_from_camera)
    return points_world @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]


def project_world(points_world: np.ndarray, world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray,
                  intr: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return project(camera_points(points_world, world_from_vehicle, vehicle_from_camera), intr)


def facing(points_world: np.ndarray, normals: np.ndarray, eye_world: np.ndarray) -> np.ndarray:
    """[N] bool: surface points whose normal faces the eye (inner points, normal 0, always pass)."""
    to_eye = eye_world - points_world
    inner = np.linalg.norm(normals, axis=1) == 0
    return inner | (np.einsum("ij,ij->i", normals, to_eye) > 0)


def box_in_view(corners_world: np.ndarray, world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray,
                intr: np.ndarray, width: int, height: int) -> bool:
    """Whether any part of a 3D box can appear in the image (conservative: near-plane crossings count)."""
    p = camera_points(corners_world, world_from_vehicle, vehicle_from_camera)
    if not (p[:, 0] > 0.05).any():
        return False
    if (p[:, 0] <= 0.05).any():
        return True
    uv, _ = project(p, intr)
    return bool(uv[:, 0].max() >= 0 and uv[:, 0].min() < width and uv[:, 1].max() >= 0 and uv[:, 1].min() < height)


def pixel_window(boxes_world: list[np.ndarray], world_from_vehicle: np.ndarray, vehicle_from_camera: np.ndarray,
                 intr: np.ndarray, width: int, height: int, pad: int = 2) -> tuple[int, int, int, int] | None:
    """Image window (row0, row1, col0, col1), half-open, holding every pixel that 3D boxes (world
    corners [8, 3] each) can cover; the whole image when one crosses the near plane; None if none shows."""
    r0, r1, c0, c1 = height, 0, width, 0
    for corners in boxes_world:
        p = camera_points(corners, world_from_vehicle, vehicle_from_camera)
        if not (p[:, 0] > 0.05).any():
            continue
        if (p[:, 0] <= 0.05).any():
            return 0, height, 0, width
        uv, _ = project(p, intr)
        c0, c1 = min(c0, int(np.floor(uv[:, 0].min())) - pad), max(c1, int(np.floor(uv[:, 0].max())) + pad + 1)
        r0, r1 = min(r0, int(np.floor(uv[:, 1].min())) - pad), max(r1, int(np.floor(uv[:, 1].max())) + pad + 1)
    r0, r1, c0, c1 = max(r0, 0), min(r1, height), max(c0, 0), min(c1, width)
    return (r0, r1, c0, c1) if r1 > r0 and c1 > c0 else None
