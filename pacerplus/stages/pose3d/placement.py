"""Root placement in the world: box track centre and heading, feet on the ground, 10 -> 30 Hz."""

from __future__ import annotations

import numpy as np

from pacerplus.core.catalogue import HEIGHTGRID
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.rotations import quat_mul, slerp_series, yaw_of, yaw_quat
from pacerplus.body.skeleton import SKELETON, Skeleton, fk_numpy, foot_box_corners


def with_heading(root_quat: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Root rotations [T, 4] turned about world z so their forward axis has yaw `heading` [T]."""
    return quat_mul(yaw_quat(np.asarray(heading) - yaw_of(root_quat)), root_quat)


def resample_series(times: np.ndarray, values: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Linear interpolation of values [T, ...] along time (ends held)."""
    flat = values.reshape(len(times), -1)
    out = np.stack([np.interp(new_times, times, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    return out.reshape((len(new_times),) + values.shape[1:])


def resample_heading(times: np.ndarray, heading: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    return np.interp(new_times, times, np.unwrap(heading))


def uniform_times(t_first: float, t_last: float, fps: float) -> np.ndarray:
    n = int(np.floor((t_last - t_first) * fps + 1e-6)) + 1
    return t_first + np.arange(n) / fps


def resample_rotations(times: np.ndarray, local_quat: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    return slerp_series(times, local_quat, new_times)


def lowest_foot_points(root_pos: np.ndarray, local_quat: np.ndarray, skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[T, 3] the lowest corner of the foot boxes (ankle and toe geoms) per frame."""
    pos, quat = fk_numpy(root_pos, local_quat, skeleton)
    corners = foot_box_corners(pos, quat, skeleton).reshape(len(root_pos), -1, 3)  # [T, 4 x 8, 3]
    return corners[np.arange(len(corners)), corners[..., 2].argmin(axis=1)]


def feet_on_ground(root_xy: np.ndarray, local_quat: np.ndarray, ground: "GroundModel",
                   skeleton: Skeleton = SKELETON) -> np.ndarray:
    """[T, 3] root positions at `root_xy` whose lowest foot point (of `skeleton`) touches the ground."""
    root = np.concatenate([root_xy, np.zeros((len(root_xy), 1))], axis=1)
    low = lowest_foot_points(root, local_quat, skeleton)
    root[:, 2] = ground.height(low[:, :2], np.arange(len(root))) - low[:, 2]
    return root


class GroundModel:
    """Ground height: the terrain height grid where there is one, else the 3D box bottom."""

    def __init__(self, grid: HeightGrid | None, box_bottom: np.ndarray) -> None:
        self.grid = grid
        self.box_bottom = np.asarray(box_bottom, float)  # [T] at the output rate

    def height(self, xy: np.ndarray, frames: np.ndarray) -> np.ndarray:
        if self.grid is not None:
            return self.grid.height_at(xy)
        return self.box_bottom[frames]

    @property
    def source(self) -> str:
        return f"{HEIGHTGRID.stage}/{HEIGHTGRID.name}" if self.grid is not None else "box bottom"
