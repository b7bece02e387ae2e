"""The scenario spec of `pacerplus animate` (YAML, schema data_schemas/animate.schema.json): the scene, the
pedestrians (reconstructed `from:` the scene, or new along a path) and the content items to splice onto
their body parts. Parsing checks the spec alone (schema, parts, gestures, files); what needs the scene
(ids, terrain extent, clip length) is checked by `pacerplus.animate.scene`. docs/animate.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pacerplus.body.skeleton import SKELETON, body_parts
from pacerplus.core.config import load_yaml_file, validate
from pacerplus.core.errors import InputError
from pacerplus.motion.gestures import GESTURES

SCHEMA = "animate.schema.json"
MOTION_SUFFIXES = (".bvh", ".npz", ".txt", ".json")  # what `read_any` reads
DEFAULT_BLEND = 0.3  # s of slerp in and out of a content window
DEFAULT_FILE_PARTS = "upper"  # a motion file's parts when the item names none


@dataclass(frozen=True)
class Camera:
    """The scene video's camera: the free one looks at `lookat` (default: the pedestrians' centroid, followed);
    with `log`, the log's camera of that name (a run's or a preset's) over the log's image when it has one."""

    azimuth: float = 90.0  # deg: 90 looks along +y (a walk along x seen from its right side)
    elevation: float = -15.0  # deg
    distance: float = 7.0  # m
    lookat: tuple[float, float, float] | None = None
    width: int = 480
    height: int = 320
    log: str | None = None  # a camera name of the log (FRONT, ...): its calibration and the vehicle's poses
    image: bool = True  # with `log`: the bodies drawn over the log's camera image (where the scene has it)

    @property
    def kind(self) -> str:
        return "free" if self.log is None else f"log:{self.log}"


@dataclass(frozen=True)
class Content:
    """One content item: `motion` on `joints` over [start, start + duration), blended in and out."""

    motion: str  # gesture name or the file as written
    file: Path | None  # the motion file (None: a gesture)
    parts: str  # the parts as written ("right_arm", "L_Elbow,L_Wrist")
    joints: tuple[str, ...]
    start: float
    duration: float
    blend: float = DEFAULT_BLEND
    loop: bool = False
    params: dict[str, Any] = field(default_factory=dict)

    @property
    def end(self) -> float:
        return self.start + self.duration


@dataclass(frozen=True)
class Pedestrian:
    """A pedestrian to animate: `source` is a scene pedestrian id, or None for a new one on `path`."""

    id: str
    source: str | None
    path: tuple[tuple[float, float], ...] = ()
    times: tuple[float, ...] | None = None  # waypoint times (s) when the path gives them
    speed: float = 1.3
    stops: tuple[tuple[float, float], ...] = ()  # (t, duration) s
    seed: int = 0
    duration: float | None = None  # s: a new one's clip length; `from`: its first `duration` s only
    content: tuple[Content, ...] = ()


@dataclass(frozen=True)
class AnimateSpec:
    file: Path
    scene: dict[str, Any]  # {"flat": True} | {"preset": {...}} | {"run": {...}}
    pedestrians: tuple[Pedestrian, ...]
    duration: float | None = None
    camera: Camera = Camera()
    data: dict[str, Any] = field(default_factory=dict)  # the mapping it was parsed from (written as DIR/spec.yaml)

    @property
    def scene_kind(self) -> str:
        return next(iter(self.scene))


def part_joints(parts: str | list[str], where: str) -> tuple[str, ...]:
    """Joint names of a part preset or a list of joint names; an unknown one is one line listing the known."""
    presets = body_parts(limbs=True)
    items = [parts] if isinstance(parts, str) else list(parts)
    joints: list[str] = []
    for item in items:
        if item in presets:
            joints += presets[item]
        elif item in SKELETON.names:
            joints.append(item)
        else:
            raise InputError(f"{where}: unknown part or joint {item!r}; parts: {', '.join(presets)}; "
                             f"joints: {', '.join(SKELETON.names)}")
    return tuple(dict.fromkeys(joints))


def gesture_joints(name: str, params: dict[str, Any]) -> tuple[str, ...]:
    """The joints gesture `name` drives (its default parts)."""
    from pacerplus.motion.gestures import Gesture, gesture_mask

    m = gesture_mask(Gesture(name, 0.0, 1.0, params=params))
    return tuple(n for n, on in zip(SKELETON.names, m) if on)


def parse_content(d: dict[str, Any], base: Path, where: str) -> Content:
    motion = str(d["motion"])
    params = dict(d.get("params") or {})
    file: Path | None = None
    if motion in GESTURES:
        default_parts: str | list[str] = list(gesture_joints(motion, params))
    elif Path(motion).suffix:
        file = (base / motion) if not Path(motion).is_absolute() else Path(motion)
        if file.suffix.lower() not in MOTION_SUFFIXES:
            raise InputError(f"{where}: {motion}: unknown motion format {file.suffix!r} (expected {', '.join(MOTION_SUFFIXES)})")
        if not file.is_file():
            raise InputError(f"{where}: motion file {file} not found")
        default_parts = DEFAULT_FILE_PARTS
    else:
        raise InputError(f"{where}: unknown gesture {motion!r}; gestures: {', '.join(sorted(GESTURES))} "
                         f"(or a motion file: {', '.join(MOTION_SUFFIXES)})")
    parts = d.get("parts", default_parts)
    written = parts if isinstance(parts, str) else ",".join(parts)
    return Content(motion, file, written, part_joints(parts, where), float(d["start"]), float(d["duration"]),
                   float(d.get("blend", DEFAULT_BLEND)), bool(d.get("loop", False)), params)


def parse_pedestrian(d: dict[str, Any], i: int, base: Path, where: str) -> Pedestrian:
    w = f"{where}: pedestrians[{i}]"
    if ("from" in d) == ("path" in d):
        raise InputError(f"{w}: give either 'from' (a pedestrian of the scene) or 'path' (a new pedestrian), not "
                         f"{'both' if 'from' in d else 'neither'}")
    content = tuple(parse_content(c, base, f"{w}.content[{k}]") for k, c in enumerate(d.get("content") or []))
    if "from" in d:
        extra = sorted(set(d) - {"from", "id", "content", "duration"})
        if extra:
            raise InputError(f"{w}: {', '.join(extra)}: only for new pedestrians (with 'path'), not with 'from'")
        return Pedestrian(id=str(d.get("id", d["from"])), source=str(d["from"]), content=content,
                          duration=float(d["duration"]) if "duration" in d else None)
    path = [tuple(float(v) for v in p) for p in d["path"]]
    timed = {len(p) == 3 for p in path}
    if len(timed) > 1:
        raise InputError(f"{w}.path: give every waypoint as [x, y] or every one as [x, y, t], not a mix")
    times = None
    if timed == {True}:
        times = tuple(p[2] for p in path)
        if len(path) < 2 or any(b <= a for a, b in zip(times, times[1:])):
            raise InputError(f"{w}.path: waypoint times must increase ({', '.join(f'{t:g}' for t in times)})")
        if "speed" in d:
            raise InputError(f"{w}: give the waypoints' times or 'speed', not both")
    stops = tuple((float(s["t"]), float(s["duration"])) for s in d.get("stops") or [])
    return Pedestrian(id=str(d.get("id", f"new_{i}")), source=None, path=tuple((p[0], p[1]) for p in path), times=times,
                      speed=float(d.get("speed", 1.3)), stops=stops, seed=int(d.get("seed", i)),
                      duration=float(d["duration"]) if "duration" in d else None, content=content)


FREE_CAMERA_KEYS = ("azimuth", "elevation", "distance", "lookat", "height")  # not with `log` (its own pose and aspect)


def parse_camera(cam: dict[str, Any], where: str) -> Camera:
    if cam.get("log") is not None:
        extra = [k for k in FREE_CAMERA_KEYS if k in cam]
        if extra:
            raise InputError(f"{where}: camera: {', '.join(extra)}: only for the free camera, not with 'log' "
                             "(the log's camera has its own pose and image aspect)")
    elif "image" in cam:
        raise InputError(f"{where}: camera: 'image' needs 'log' (a camera of the log)")
    return Camera(**{k: (tuple(v) if k == "lookat" else v) for k, v in cam.items()})


def with_camera(spec: AnimateSpec, option: str) -> AnimateSpec:
    """`spec` with the CLI's --camera: 'free' (the spec's free-camera keys kept) or 'log:NAME'."""
    from dataclasses import replace

    cam = {k: v for k, v in (spec.data.get("camera") or {}).items() if k not in ("log", "image")}
    if option.startswith("log:") and option[4:]:
        cam = {k: v for k, v in cam.items() if k not in FREE_CAMERA_KEYS} | {"log": option[4:]}
    elif option != "free":
        from pacerplus.core.errors import UsageError

        raise UsageError(f"--camera {option!r}: expected free or log:NAME (e.g. log:FRONT)")
    data = {**spec.data, "camera": cam}
    return replace(spec, camera=parse_camera(cam, str(spec.file)), data=data)


def load_spec(path: Path) -> AnimateSpec:
    """The spec file, checked by its schema and then item by item; every problem one InputError line."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: spec file not found")
    data = load_yaml_file(path, "animate spec")
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a mapping with 'scene' and 'pedestrians'")
    return parse_spec(data, path)


def parse_spec(data: dict[str, Any], path: Path) -> AnimateSpec:
    """A spec from its mapping (a file's or `text.text_to_spec`'s); `path` names it and anchors relative files."""
    validate(data, SCHEMA, str(path))
    base = path.parent
    peds = tuple(parse_pedestrian(d, i, base, str(path)) for i, d in enumerate(data["pedestrians"]))
    ids = [p.id for p in peds]
    dup = sorted({x for x in ids if ids.count(x) > 1})
    if dup:
        raise InputError(f"{path}: pedestrian id(s) {', '.join(map(repr, dup))} given twice (name them with 'id')")
    camera = parse_camera(data.get("camera") or {}, str(path))
    return AnimateSpec(path, dict(data["scene"]), peds, float(data["duration"]) if "duration" in data else None, camera, data)
