"""What the humanoid tracks: the nominal motion (reference + infill prior) and the mask, per 30 Hz frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip
from pacerplus.core.rotations import quat_apply, yaw_of
from pacerplus.body.skeleton import SKELETON, centre_of_mass, foot_lowest_points, joint_linear_velocity
from pacerplus.stages.simulate.interface import Goal
from pacerplus.body.feet import CONTACT_HEIGHT, foot_contact, foot_points
from pacerplus.stages.simulate.model import hinge_angles

PACE_SMOOTHING = 1.0  # s: the root speed is averaged over this window (about a stride) before judging the pace
PACE_WINDOW = (0.5, 1.0)  # s before / after a frame over which the pace must hold for it to count as steady
PACE_RATIO = (0.5, 0.8)  # slowest / fastest averaged speed in the window: steadiness ramps from 0 to 1 across these
PLANTED_SLIDE = (0.006, 0.003)  # m/frame: the reference's own foot sliding (evaluate's FS, 1 s average) mapped to planted 0 -> 1 (3 = the FS goal, 6 = twice it)


@dataclass(frozen=True)
class TrackingTarget:
    fps: float
    t: np.ndarray  # [T]
    root_pos: np.ndarray  # [T, 3]
    root_quat: np.ndarray  # [T, 4]
    root_vel: np.ndarray  # [T, 3]
    joint_pos: np.ndarray  # [T, 24, 3] world
    joint_rot: np.ndarray  # [T, 24, 4] world
    joint_vel: np.ndarray  # [T, 24, 3]
    local_quat: np.ndarray  # [T, 24, 4]
    hinge: np.ndarray  # [T, 69] nominal hinge angles
    hinge_vel: np.ndarray  # [T, 69]
    mask: np.ndarray  # [T, 24] bool
    foot_contact: np.ndarray  # [T, 2] left / right
    com: np.ndarray  # [T, 3] whole-body centre of mass (world; the humanoid's uniform density)
    steady: np.ndarray  # [T] 1 where the reference keeps a steady pace on planted feet (`steady_pace` x `planted_feet`)

    @property
    def num_frames(self) -> int:
        return int(self.t.shape[0])

    def goal(self, k: int, terrain: HeightGrid | None, n_future: int = 10, dt_future: float = 0.5,
             map_size: int = 11, map_cell: float = 0.1) -> Goal:
        k = int(np.clip(k, 0, self.num_frames - 1))
        fut = np.clip(k + np.round(np.arange(1, n_future + 1) * dt_future * self.fps).astype(int), 0, self.num_frames - 1)
        return Goal(
            frame=k, t=float(self.t[k]), root_future=self.root_pos[fut], root_pos=self.root_pos[k],
            root_quat=self.root_quat[k], root_vel=self.root_vel[k], joint_pos=self.joint_pos[k],
            joint_rot=self.joint_rot[k], joint_vel=self.joint_vel[k], hinge_ref=self.hinge[k],
            hinge_vel=self.hinge_vel[k], mask=self.mask[k],
            height_map=local_height_map(terrain, self.root_pos[k], float(yaw_of(self.root_quat[k])), map_size, map_cell),
            foot_contact=self.foot_contact[k], map_cell=map_cell, com=self.com[k],
        )


def local_height_map(terrain: HeightGrid | None, centre: np.ndarray, yaw: float, size: int, cell: float) -> np.ndarray:
    """[size, size] terrain heights on a heading-aligned grid centred under `centre` (0 = flat ground)."""
    if terrain is None:
        return np.zeros((size, size))
    ax = (np.arange(size) - (size - 1) / 2) * cell
    gx, gy = np.meshgrid(ax, ax, indexing="xy")
    c, s = np.cos(yaw), np.sin(yaw)
    xy = np.stack([centre[0] + c * gx - s * gy, centre[1] + s * gx + c * gy], axis=-1)
    return terrain.height_at(xy)


def build_target(nominal: MotionClip, mask: np.ndarray, terrain: HeightGrid | None = None,
                 contact_height: float = CONTACT_HEIGHT) -> TrackingTarget:
    """The tracking target from a nominal clip at 30 Hz (mask-0 joints already infilled) and its mask; a
    reference foot body whose lowest point is within `contact_height` (run.contact_height) of the terrain is down."""
    mask = np.asarray(mask, bool)
    if mask.shape != (nominal.num_frames, SKELETON.num_joints):
        raise ValueError(f"mask shape {mask.shape} does not match the clip ({nominal.num_frames} frames)")
    pos, rot = nominal.fk()
    hinge = np.unwrap(hinge_angles(nominal.local_quat), axis=0)
    fps = float(nominal.fps)
    vel = joint_linear_velocity(pos, fps)
    hinge_vel = np.gradient(hinge, 1.0 / fps, axis=0) if nominal.num_frames > 1 else np.zeros_like(hinge)
    low = foot_lowest_points(pos, rot)  # [T, 4, 3] L_Ankle, L_Toe, R_Ankle, R_Toe
    ground = np.zeros(low.shape[:2]) if terrain is None else terrain.height_at(low[..., :2])
    near = low[..., 2] - ground <= contact_height
    contact = np.stack([near[:, 0] | near[:, 1], near[:, 2] | near[:, 3]], axis=1).astype(float)
    return TrackingTarget(
        fps=fps, t=nominal.times, root_pos=nominal.root_pos, root_quat=nominal.root_quat, root_vel=vel[:, 0],
        joint_pos=pos, joint_rot=rot, joint_vel=vel, local_quat=nominal.local_quat, hinge=hinge,
        hinge_vel=hinge_vel, mask=mask, foot_contact=contact, com=centre_of_mass(pos, rot),
        steady=steady_pace(nominal.root_pos, fps) * planted_feet(pos, rot, terrain, fps, contact_height),
    )


def planted_feet(joint_pos: np.ndarray, joint_rot: np.ndarray, terrain: HeightGrid | None, fps: float,
                 contact_height: float = CONTACT_HEIGHT) -> np.ndarray:
    """[T] in [0, 1]: how well the reference's own feet stay put where they are down.

    The reference's FS as the evaluate stage measures it (sole-centre steps of the foot bodies in
    `foot_contact` at both frames), averaged over PACE_SMOOTHING around each frame, maps
    linearly from PLANTED_SLIDE[0] (0) to PLANTED_SLIDE[1] (1); windows without a
    foot down count as planted. A procedural or captured walk slides ~1 mm/frame; perceived
    references whose feet skate get 0, so no cost asks the humanoid to plant feet its reference drags.
    """
    T = joint_pos.shape[0]
    if T < 2:
        return np.ones(T)
    pts = foot_points(joint_pos, joint_rot)  # [T, 4, 3]
    ground = np.zeros(pts.shape[:2]) if terrain is None else terrain.height_at(pts[..., :2])
    down = foot_contact(pts, ground, contact_height)
    events = down[:-1] & down[1:]
    step = np.linalg.norm(np.diff(pts[..., :2], axis=0), axis=-1) * events
    size = max(1, int(round(PACE_SMOOTHING * fps)))
    slide = uniform_filter1d(np.append(step.sum(1), 0.0), size, mode="nearest")
    count = uniform_filter1d(np.append(events.sum(1), 0).astype(float), size, mode="nearest")
    per_event = np.where(count > 0, slide / np.maximum(count, 1e-9), 0.0)
    hi, lo = PLANTED_SLIDE
    return np.clip((hi - per_event) / (hi - lo), 0.0, 1.0)


def steady_pace(root_pos: np.ndarray, fps: float) -> np.ndarray:
    """[T] in [0, 1]: how steadily the reference keeps its pace around each frame.

    The root's horizontal speed is averaged over PACE_SMOOTHING (so a stride's own speed swing does
    not count); the ratio of the slowest to the fastest average within PACE_WINDOW of a frame maps
    linearly from PACE_RATIO[0] (0) to PACE_RATIO[1] (1). Starting off, stopping and standing give 0.
    """
    if root_pos.shape[0] < 2:
        return np.zeros(root_pos.shape[0])
    speed = np.linalg.norm(np.gradient(root_pos[:, :2], 1.0 / fps, axis=0), axis=1)
    avg = uniform_filter1d(speed, max(1, int(round(PACE_SMOOTHING * fps))), mode="nearest")
    before, after = (int(round(w * fps)) for w in PACE_WINDOW)
    size = before + after + 1
    origin = before - size // 2  # the window of frame k: [k - before, k + after]
    lo = minimum_filter1d(avg, size, mode="nearest", origin=origin)
    hi = maximum_filter1d(avg, size, mode="nearest", origin=origin)
    ratio = lo / np.maximum(hi, 1e-6)
    return np.clip((ratio - PACE_RATIO[0]) / (PACE_RATIO[1] - PACE_RATIO[0]), 0.0, 1.0)


def heading_frame(vec_world: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """World vectors [..., 3] expressed in the heading frame (rotated by -yaw about z)."""
    c, s = np.cos(yaw), np.sin(yaw)
    x, y = vec_world[..., 0], vec_world[..., 1]
    return np.stack([c * x + s * y, -s * x + c * y, vec_world[..., 2]], axis=-1)


__all__ = ["TrackingTarget", "build_target", "heading_frame", "planted_feet", "steady_pace", "local_height_map", "quat_apply"]
