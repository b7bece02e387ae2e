"""Short test videos with ground truth: one camera of a synthetic scenario rendered at 30 fps.

The tests and benchmarks/bench_video.py make their videos here: a scenario of pacerplus.synth (its
scene, pedestrians and camera) with the ego held still, one camera rendered frame by frame and
encoded with OpenCV, and per pedestrian and frame the truth the importer is scored against: the
3D box centre on the ground in the camera's ground frame (origin on the ground below the camera,
x along the view, z up; the frame `import-video` writes its boxes in), its tight 2D box and whether
enough of it shows.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np

from pacerplus.core.resources import headless_gl
from pacerplus.synth.spec import CameraSpec, EgoSpec, Scenario

headless_gl()

MIN_VISIBLE_PIXELS = 150  # a pedestrian with fewer pixels in view counts as not visible


@dataclass(frozen=True)
class VideoTruth:
    """Per pedestrian i and frame k (arrays [P, K, ...]), in the camera's ground frame."""

    ped_ids: tuple[str, ...]
    times: np.ndarray  # [K] s from the first frame
    centre: np.ndarray  # [P, K, 3] 3D box centre (m)
    box: np.ndarray  # [P, K, 4] tight pixel box x0, y0, x1, y1 (NaN where not seen)
    pixels: np.ndarray  # [P, K] pixels of the pedestrian in the image
    camera: CameraSpec
    width: int
    height: int

    @property
    def visible(self) -> np.ndarray:
        """[P, K] bool: enough of the pedestrian shows (MIN_VISIBLE_PIXELS)."""
        return self.pixels >= MIN_VISIBLE_PIXELS


def still_camera(scenario: Scenario, width: int, height: int, duration: float | None = None) -> Scenario:
    """The scenario with the ego standing at its start, at another image size and length."""
    ego = EgoSpec(x0=scenario.ego.x0, lane_y=scenario.ego.lane_y, speeds=((0.0, 0.0),))
    return replace(scenario, ego=ego, width=int(width), height=int(height),
                   duration=float(duration if duration is not None else scenario.duration))


def render_video(scenario: Scenario, out: Path, camera: str = "FRONT", fps: float = 30.0,
                 fourcc: str = "mp4v", own_bodies: bool = False) -> VideoTruth:
    """Render `camera` of a (still-ego) scenario to the video file `out`; returns its truth.
    Every pedestrian is the mean skeleton (about 1.61 m to the top of the head), unless
    `own_bodies`: then each has the body `scenario.bodies` draws for it (synth/bodies.py; a
    `BodyVariation(height=(1.2, 1.2))` is a child)."""
    import mujoco

    from pacerplus.synth import ego as ego_motion
    from pacerplus.synth import labels as lab
    from pacerplus.synth.generate import T0_MICROS
    from pacerplus.synth.motion import pedestrian_clip, pedestrian_motions
    from pacerplus.synth.pedestrians import PosedClip, pose_pedestrian
    from pacerplus.synth.render import CameraRenderer
    from pacerplus.synth.scene import build_scene
    from pacerplus.synth.terrain import terrain_height

    cam = next((c for c in scenario.cameras if c.name == camera), None)
    if cam is None:
        raise ValueError(f"scenario {scenario.name} has no camera {camera}")
    n = int(round(scenario.duration * fps))
    times = np.arange(n) / fps
    t0 = T0_MICROS * 1e-6
    ground = lambda x, y: terrain_height(scenario.terrain, x, y)  # noqa: E731
    if own_bodies:
        posed = pedestrian_motions(scenario, float(times[-1]) + 0.1, t0, ground)[1]
        scene = build_scene(scenario, [p.skeleton for p in posed])
    else:
        posed = [PosedClip(pedestrian_clip(p, float(times[-1]) + 0.1, t0, ground)) for p in scenario.pedestrians]
        scene = build_scene(scenario)
    wfv = ego_motion.world_from_vehicle(scenario.ego, np.zeros(1))[0]
    scene.set_ego_pose(wfv)
    vfw = np.linalg.inv(wfv)
    offset = np.array([cam.position[0], cam.position[1], 0.0])  # vehicle frame -> camera ground frame
    renderer = CameraRenderer(scene, scenario.width, scenario.height)
    out.parent.mkdir(parents=True, exist_ok=True)
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*fourcc), fps, (scenario.width, scenario.height))
    if not writer.isOpened():
        raise RuntimeError(f"{out}: OpenCV cannot write a {fourcc} video")
    P = len(posed)
    centre = np.full((P, n, 3), np.nan)
    box = np.full((P, n, 4), np.nan)
    pixels = np.zeros((P, n), int)
    try:
        for k, t in enumerate(times):
            for i, p in enumerate(posed):
                pose_pedestrian(scene.data, scene.ped_mocap[i], p, p.frame_at(p.clip.t0 + t))
            mujoco.mj_forward(scene.model, scene.data)
            rgb = renderer.render_rgb(cam.name)
            pix = renderer.segment_pixels(scene.geom_owner >= 0)
            owner = scene.geom_owner[pix.geom]
            for i, p in enumerate(posed):
                f = p.frame_at(p.clip.t0 + t)
                b = lab.pedestrian_box(scene.model, scene.data, scene.ped_geoms(i), p.rotations[f][0])
                c = vfw[:3, :3] @ b.centre + vfw[:3, 3] - offset
                centre[i, k] = c
                mine = owner == i
                pixels[i, k] = int(mine.sum())
                if mine.any():
                    rows, cols = pix.rows[mine], pix.cols[mine]
                    box[i, k] = (cols.min(), rows.min(), cols.max() + 1, rows.max() + 1)
            writer.write(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    finally:
        writer.release()
        renderer.close()
    return VideoTruth(ped_ids=tuple(scene.ped_ids), times=times, centre=centre, box=box, pixels=pixels,
                      camera=cam, width=scenario.width, height=scenario.height)
