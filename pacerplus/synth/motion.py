"""Pedestrian motions for a scenario: a world-frame MotionClip at 30 Hz per PedestrianSpec.

An adapter onto the body team's generator (`pacerplus.motion.procedural`: planted feet,
curb-aware steps, slopes, stops, gestures), walked on the scenario's exact terrain height.
"""

from __future__ import annotations

import numpy as np

from pacerplus.motion import procedural
from pacerplus.motion.clip import MotionClip
from pacerplus.motion.gestures import Gesture
from pacerplus.synth.bodies import Body, fit_clip, scenario_bodies, skeleton_of
from pacerplus.synth.pedestrians import PosedClip
from pacerplus.synth.spec import PedestrianSpec, Scenario

FPS = 30.0

GESTURE_NAMES = {"wave": "wave", "phone": "phone_call", "point": "point"}


def procedural_spec(spec: PedestrianSpec, duration: float):
    """The body team's procedural.PedestrianSpec for one of our pedestrians (clip time from 0)."""
    path = [tuple(map(float, p)) for p in spec.path]
    heading = None
    if spec.style == "stand" or spec.speed <= 0.0:
        if len(path) > 1:
            heading = float(np.arctan2(path[1][1] - path[0][1], path[1][0] - path[0][0]))
        path = path[:1]
    stops = [procedural.Stop(float(a), float(d)) for a, d in spec.stops]
    if spec.start_time > 0:
        stops.insert(0, procedural.Stop(0.0, float(spec.start_time)))
    gestures = [Gesture(GESTURE_NAMES.get(g, g), float(a), float(b)) for g, a, b in spec.gestures]
    return procedural.PedestrianSpec(
        path=path, speed=float(spec.speed) if len(path) > 1 else 0.0, gestures=gestures, stops=stops,
        seed=int(spec.palette_seed % (1 << 31)), duration=float(duration), t0=0.0, fps=FPS,
        start_speed=0.0 if spec.start_time > 0 else None, heading=heading)


def pedestrian_clip(spec: PedestrianSpec, duration: float, t0: float, ground) -> MotionClip:
    """The pedestrian's world-frame MotionClip at 30 Hz over [t0, t0 + duration].

    Made by `pacerplus.motion.procedural` (planted feet, curb-aware steps, slopes,
    gestures) on the scenario's exact terrain height function.
    """
    height = lambda xy: ground(np.asarray(xy)[..., 0], np.asarray(xy)[..., 1])  # noqa: E731
    clip = procedural.generate(procedural_spec(spec, duration), height)
    meta = {**clip.meta, "source": "pacerplus.motion.procedural", "style": spec.style,
            "gestures": [list(g) for g in spec.gestures]}
    return MotionClip(clip.root_pos, clip.local_quat, fps=clip.fps, t0=t0, meta=meta)


def pedestrian_motions(scenario: Scenario, duration: float, t0: float, ground
                       ) -> tuple[list[MotionClip], list[PosedClip], list[Body | None]]:
    """Every pedestrian's clip on its own body (scenario.bodies; else the mean skeleton's clip),
    posed on that body's skeleton, and the bodies (None = mean skeleton). Build the scene with
    `[p.skeleton for p in posed]` so the shapes match."""
    bodies = scenario_bodies(scenario)
    clips = []
    for spec, body in zip(scenario.pedestrians, bodies):
        clip = pedestrian_clip(spec, duration, t0, ground)
        clips.append(clip if body is None else fit_clip(clip, body, ground))
    posed = [PosedClip(c, skeleton_of(b)) for c, b in zip(clips, bodies)]
    return clips, posed, bodies
