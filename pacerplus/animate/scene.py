"""The scene of an animate spec (flat ground, a synthetic preset's scenario, or a run's segment) and each
pedestrian's base motion and mask in it, with the checks that need the scene: ids, the terrain's extent,
the clip's length. Nothing here writes a file. docs/animate.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from pacerplus.animate.spec import AnimateSpec, Pedestrian
from pacerplus.body.skeleton import SKELETON
from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.motion.clip import MotionClip

if TYPE_CHECKING:
    from pacerplus.animate.logcam import LogCamera

PRESET_GRID_CELL = 0.05  # m: a preset's analytic terrain sampled for the simulation (the curbs stay sharp)
FRAME = 1.0 / 30.0

BaseFn = Callable[[], tuple[MotionClip, "np.ndarray | None"]]  # (clip, mask or None: all tracked)
CameraFn = Callable[[str, str], "LogCamera"]  # (camera name, where) -> the log's camera, or one InputError line


@dataclass
class Scene:
    name: str  # "flat", the preset's segment name, the run's segment
    terrain: HeightGrid | None  # None: flat ground z = 0
    props: tuple = ()  # pacerplus.synth.spec.Prop: drawn in the video (the simulation sees only the terrain)
    bases: dict[str, BaseFn] = field(default_factory=dict)  # pedestrian id -> its base motion and mask
    segment_dir: Path | None = None  # a run's segment folder
    variant: str = "masked"  # a run's simulation shown as the original
    camera: CameraFn | None = None  # the log's cameras (a run's or a preset's; None: flat ground has none)
    t0: float = 0.0  # s: the scene's first time (a run's first log frame); new pedestrians start here in the video


def _preset_scene(d: dict) -> Scene:
    from pacerplus.synth.motion import pedestrian_clip
    from pacerplus.synth.presets import PRESETS, preset_scenarios, segment_name
    from pacerplus.synth.terrain import height_grid, terrain_height

    name, seed = d["name"], int(d.get("seed", 0))
    if name not in PRESETS:
        raise InputError(f"scene.preset: unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    scenarios = {s.name: s for s in preset_scenarios(name, seed)}
    which = d.get("scenario", next(iter(scenarios)))
    if which not in scenarios:
        raise InputError(f"scene.preset: preset {name!r} has no scenario {which!r}; scenarios: {', '.join(scenarios)}")
    sc = scenarios[which]
    ground = lambda x, y: terrain_height(sc.terrain, x, y)  # noqa: E731

    def base(p) -> BaseFn:
        return lambda: (pedestrian_clip(p, sc.duration, 0.0, ground), None)

    from pacerplus.animate.logcam import preset_camera

    return Scene(segment_name(name, sc, seed), height_grid(sc.terrain, sc.grid_extent, PRESET_GRID_CELL), sc.props,
                 {p.ped_id: base(p) for p in sc.pedestrians}, camera=lambda cam, where: preset_camera(sc, cam, where))


def _run_scene(d: dict, spec_dir: Path) -> Scene:
    from pacerplus.core.catalogue import MASK, read_heightgrid, read_mask, read_reference, read_segment
    from pacerplus.core.catalogue import find_segment_dir

    run_dir = Path(d["dir"]) if Path(d["dir"]).is_absolute() else spec_dir / d["dir"]
    seg_dir = find_segment_dir(run_dir, d.get("segment"))
    seg = read_segment(seg_dir)

    def base(ped: str) -> BaseFn:
        def load() -> tuple[MotionClip, np.ndarray | None]:
            clip = read_reference(seg_dir, ped)
            has_mask = MASK.path(seg_dir, ped).is_file()
            return clip, read_mask(seg_dir, ped, clip.num_frames).mask if has_mask else None
        return load

    from pacerplus.core.catalogue import HEIGHTGRID

    from pacerplus.animate.logcam import run_camera
    from pacerplus.core.artefacts import read_parquet
    from pacerplus.core.catalogue import FRAMES

    terrain = read_heightgrid(seg_dir) if HEIGHTGRID.path(seg_dir).is_file() else None
    log_dir = None if d.get("log") is None else (Path(d["log"]) if Path(d["log"]).is_absolute() else spec_dir / d["log"])
    t0 = float(min(read_parquet(FRAMES.path(seg_dir), columns=["t"]).column("t").to_pylist())) if FRAMES.path(seg_dir).is_file() else 0.0
    return Scene(seg["segment"], terrain, (), {p: base(p) for p in seg["pedestrians"]}, seg_dir, d.get("variant", "masked"),
                 lambda cam, where: run_camera(seg_dir, log_dir, seg["segment"], cam, where), t0)


def load_scene(spec: AnimateSpec) -> Scene:
    kind = spec.scene_kind
    if kind == "flat":
        return Scene("flat", None)
    if kind == "preset":
        return _preset_scene(spec.scene["preset"])
    return _run_scene(spec.scene["run"], spec.file.parent)


def check_on_terrain(p: Pedestrian, terrain: HeightGrid | None, where: str) -> None:
    """Refuse a waypoint outside the terrain's grid (flat ground: anywhere)."""
    if terrain is None:
        return
    x0, x1, y0, y1 = terrain.extent
    for x, y in p.path:
        if not (x0 <= x <= x1 and y0 <= y <= y1):
            raise InputError(f"{where}: waypoint ({x:g}, {y:g}) is off the terrain (x {x0:g}..{x1:g}, y {y0:g}..{y1:g} m)")


def new_base(p: Pedestrian, terrain: HeightGrid | None, duration: float | None, where: str) -> MotionClip:
    """A new pedestrian's procedural walk (`motion.procedural.generate`) along its path on the terrain.
    Waypoint times: the cruise speed is the path's length over the first-to-last time span, and the walk
    starts (from standing) at the first time."""
    from pacerplus.motion.procedural import PedestrianSpec, Stop, generate

    stops = [Stop(t, d) for t, d in p.stops]
    speed, start_speed = p.speed, None
    if p.times is not None:
        xy = np.asarray(p.path, float)
        speed = float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum()) / (p.times[-1] - p.times[0])
        if speed > 3.5:
            raise InputError(f"{where}: the waypoint times need {speed:.2f} m/s (at most 3.5)")
        if p.times[0] > 0:
            stops.insert(0, Stop(0.0, p.times[0]))
            start_speed = 0.0
    spec = PedestrianSpec(path=list(p.path), speed=speed, stops=stops, seed=p.seed, duration=p.duration or duration,
                          start_speed=start_speed)
    clip = generate(spec, terrain)
    clip.meta = {**clip.meta, "source": "pacerplus.motion.procedural"}
    return clip


def base_motion(p: Pedestrian, i: int, scene: Scene, spec: AnimateSpec) -> tuple[MotionClip, np.ndarray]:
    """(base clip, base mask [T, 24]) of pedestrian `p`, with every scene check on it and its content."""
    where = f"{spec.file}: pedestrians[{i}] ({p.id})"
    if p.source is not None:
        if p.source not in scene.bases:
            known = ", ".join(map(repr, scene.bases)) or "none"
            raise InputError(f"{where}: unknown pedestrian {p.source!r}; the scene ({scene.name}) has: {known}")
        clip, mask = scene.bases[p.source]()
        if p.duration is not None and p.duration < clip.duration:
            n = int(round(p.duration * clip.fps)) + 1
            clip, mask = clip.slice(0, n), None if mask is None else mask[:n]
    else:
        check_on_terrain(p, scene.terrain, where)
        clip, mask = new_base(p, scene.terrain, spec.duration, where), None
    if mask is None:
        mask = np.ones((clip.num_frames, SKELETON.num_joints), bool)
    for k, c in enumerate(p.content):
        if c.end > clip.duration + FRAME + 1e-9:
            raise InputError(f"{where}.content[{k}]: {c.motion} from {c.start:g} s to {c.end:g} s is outside the clip "
                             f"(0 to {clip.duration:.2f} s)")
    return clip, mask
