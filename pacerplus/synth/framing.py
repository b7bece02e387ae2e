"""Where a scenario's pedestrians fall in its cameras, from the layout and camera model alone.

No rendering: each pedestrian's motion clip is sampled at the log frames, its 24 joints are
projected through the ego pose and the pinhole camera model, and a frame counts as framed in a
camera when most joints land inside that camera's image. Used to check that every scenario puts
its pedestrians where the cameras look.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.synth import ego as ego_motion
from pacerplus.synth.labels import project_world
from pacerplus.synth.motion import pedestrian_clip
from pacerplus.synth.pedestrians import PosedClip
from pacerplus.synth.sensors import intrinsic, vehicle_from_camera
from pacerplus.synth.spec import Scenario
from pacerplus.synth.terrain import terrain_height

LOG_HZ = 10
MOST_JOINTS = 0.75  # share of the 24 joints that must project inside the image for a frame to count


@dataclass(frozen=True)
class Framing:
    """One pedestrian in one camera: per log frame, the share of joints inside the image and the height (px)."""

    ped_id: str
    camera: str
    joints_inside: np.ndarray  # [T] share of joints in front of the camera and inside the image
    height_px: np.ndarray  # [T] projected vertical extent of the joints (px; 0 unless every joint is inside)

    def framed(self, most: float = MOST_JOINTS) -> np.ndarray:
        """[T] bool: most of the body projects inside the image."""
        return self.joints_inside >= most

    def framed_share(self, most: float = MOST_JOINTS) -> float:
        return float(self.framed(most).mean())


def log_times(duration: float) -> np.ndarray:
    """Log frame times (s from the segment start) at 10 Hz, as the generator writes them."""
    return np.arange(int(round(duration * LOG_HZ))) / LOG_HZ


def scenario_framing(scenario: Scenario) -> list[Framing]:
    """Framing of every pedestrian in every camera of a scenario (one entry per pair)."""
    t_log = log_times(scenario.duration)
    poses = ego_motion.world_from_vehicle(scenario.ego, t_log)
    ground = lambda x, y: terrain_height(scenario.terrain, x, y)  # noqa: E731
    out = []
    for spec in scenario.pedestrians:
        posed = PosedClip(pedestrian_clip(spec, float(t_log[-1]), 0.0, ground))
        joints = posed.positions[[posed.frame_at(t) for t in t_log]]  # [T, 24, 3]
        for cam in scenario.cameras:
            intr, extr = intrinsic(cam, scenario.width, scenario.height), vehicle_from_camera(cam)
            share, height = np.zeros(len(t_log)), np.zeros(len(t_log))
            for k in range(len(t_log)):
                uv, front = project_world(joints[k], poses[k], extr, intr)
                inside = front & (uv[:, 0] >= 0) & (uv[:, 0] < scenario.width) & (uv[:, 1] >= 0) & (uv[:, 1] < scenario.height)
                share[k] = inside.mean()
                height[k] = np.ptp(uv[:, 1]) if inside.all() else 0.0
            out.append(Framing(spec.ped_id, cam.name, share, height))
    return out


def framed_any(framings: list[Framing], ped_id: str, most: float = MOST_JOINTS) -> np.ndarray:
    """[T] bool: the pedestrian is framed (most joints inside the image) in at least one camera."""
    return np.any([f.framed(most) for f in framings if f.ped_id == ped_id], axis=0)
