"""Typed descriptions of a synthetic scenario: what the scene builder, sensors and writer read."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class TerrainPiece:
    """A convex prism standing on z = -0.5: a rectangular footprint with a piecewise-linear top.

    The top height varies along one axis (`axis` 'x' or 'y') following `profile`, pairs of
    (coordinate, height) within the footprint (one pair = constant height). The profile must be
    concave (ramps, plateaus, rounded bumps) so the prism stays convex.
    """

    name: str
    x: tuple[float, float]  # footprint x range (m, world)
    y: tuple[float, float]  # footprint y range (m, world)
    profile: tuple[tuple[float, float], ...]  # (coordinate along axis, top height)
    axis: str = "x"
    material: str = "sidewalk"


@dataclass(frozen=True)
class Prop:
    """A static occluder: kind in {'car', 'pole', 'bin', 'tree', 'building'}."""

    kind: str
    x: float
    y: float
    yaw: float = 0.0  # rad, about world z
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)  # full extents (m); 0 = the kind's default
    colour: tuple[float, float, float] = (0.5, 0.5, 0.5)


@dataclass(frozen=True)
class PedestrianSpec:
    """One pedestrian: a path (world xy waypoints) walked with a motion style and gestures."""

    ped_id: str
    path: tuple[tuple[float, float], ...]
    speed: float = 1.3  # m/s along the path (0 = stands at the first waypoint)
    style: str = "walk"  # walk | run | stand
    gestures: tuple[tuple[str, float, float], ...] = ()  # (gesture name, start s, end s)
    stops: tuple[tuple[float, float], ...] = ()  # (start s, duration s) pauses along the path
    start_time: float = 0.0  # s after the segment start when walking begins
    palette_seed: int = 0  # picks skin / shirt / trousers / shoes colours (and, when bodies vary, the body)


@dataclass(frozen=True)
class EgoSpec:
    """The ego vehicle drives along +x at y = `lane_y` with a piecewise-linear speed profile."""

    x0: float = 0.0
    lane_y: float = -1.75
    speeds: tuple[tuple[float, float], ...] = ((0.0, 5.0),)  # (time s, speed m/s), 0..15 m/s


@dataclass(frozen=True)
class CameraSpec:
    """A Waymo-like camera: name, mounting (vehicle frame) and pinhole intrinsics."""

    name: str  # Waymo camera name: FRONT, FRONT_LEFT, FRONT_RIGHT, SIDE_LEFT, SIDE_RIGHT
    position: tuple[float, float, float]  # vehicle frame (m)
    yaw: float  # rad, 0 = looking forward, + = to the left
    pitch: float = 0.0  # rad, + = looking down
    hfov: float = 0.87  # horizontal field of view (rad)


@dataclass(frozen=True)
class LidarNoise:
    """What makes a synthetic LiDAR return imperfect; the defaults are the `benchmark` preset's.

    Each pixel's beam is `sub_rays` rays: its nominal direction plus a ring at half the full
    `divergence` angle around it. Where at least half of them hit, the pixel returns the mean of
    their ranges (so a beam straddling a person's edge returns a point between the person and the
    background, like a real mixed return), else nothing. Then a return is dropped with probability
    `dropout + dropout_grazing * (1 - |cos incidence|) + dropout_far * range / max_range`, and
    Gaussian noise of `range_sigma` is added to the range of the rest. Random draws come from the
    generation seed and the scenario name (deterministic).
    """

    range_sigma: float = 0.02  # m, Gaussian range noise (a few cm for automotive LiDARs)
    dropout: float = 0.02  # share of returns lost at normal incidence, near range
    dropout_grazing: float = 0.10  # extra loss share at grazing incidence (x (1 - |cos|))
    dropout_far: float = 0.05  # extra loss share at max_range (linear in range)
    divergence: float = 0.003  # rad, full beam divergence angle (0 = one ray per pixel)
    sub_rays: int = 5  # rays per pixel: the nominal one + (sub_rays - 1) on the divergence ring


@dataclass(frozen=True)
class LidarSpec:
    """A spinning top LiDAR: 64 beams between the inclination limits, `columns` azimuth bins.

    `noise` None = ideal returns (exact range of one ray per pixel, no dropout)."""

    position: tuple[float, float, float] = (1.43, 0.0, 2.18)
    beams: int = 64
    columns: int = 1024
    inclination_min: float = -0.3075  # rad (about -17.6 deg, Waymo TOP)
    inclination_max: float = 0.0436  # rad (about +2.5 deg)
    max_range: float = 75.0  # m
    noise: LidarNoise | None = None


@dataclass(frozen=True)
class BodyVariation:
    """Ranges (uniform) of each pedestrian's own body, drawn from its palette seed; see synth/bodies.py.

    Factors multiply the mean skeleton's (pacerplus/body/smpl24_skeleton.yaml) segments before one
    overall scale brings the body to its standing height (sole to the top of the head sphere; the
    mean skeleton stands 1.65 m in its A-pose). Defaults are the `benchmark` preset's.
    """

    height: tuple[float, float] = (1.50, 1.95)  # m, standing height
    legs: tuple[float, float] = (0.90, 1.10)  # thigh and shin length
    arms: tuple[float, float] = (0.90, 1.10)  # upper arm, forearm and hand length
    torso: tuple[float, float] = (0.92, 1.08)  # pelvis-to-neck length
    shoulders: tuple[float, float] = (0.88, 1.12)  # collar-bone and shoulder width
    hips: tuple[float, float] = (0.88, 1.15)  # hip joint spacing
    girth: tuple[float, float] = (0.85, 1.30)  # capsule / sphere radii of the trunk and limbs
    head: tuple[float, float] = (0.93, 1.07)  # head sphere radius and neck length


@dataclass(frozen=True)
class Scenario:
    """Everything needed to generate one synthetic segment."""

    name: str
    duration: float  # s
    terrain: tuple[TerrainPiece, ...]
    props: tuple[Prop, ...]
    pedestrians: tuple[PedestrianSpec, ...]
    ego: EgoSpec
    cameras: tuple[CameraSpec, ...]
    lidar: LidarSpec
    width: int = 480  # image size (px), all cameras
    height: int = 320
    terrain_kind: str = "flat"  # flat | curb | slope (for benchmark tables)
    occlusion: str = "none"  # none | legs_behind_car | out_of_frame | behind_pedestrian | far
    grid_cell: float = 0.02  # ground-truth HeightGrid cell (m)
    grid_extent: tuple[float, float, float, float] = (-5.0, 40.0, -8.0, 8.0)  # x0, x1, y0, y1
    tags: dict[str, str] = field(default_factory=dict)
    bodies: BodyVariation | None = None  # None = every pedestrian is the mean skeleton
    textured_clothing: bool = False  # shirt / trousers patterned (per-person textures) instead of flat colours
