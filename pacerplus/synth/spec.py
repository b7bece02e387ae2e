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
    palette_seed: int = 0  # picks skin / shirt / trousers / shoes colours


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
class LidarSpec:
    """A spinning top LiDAR: 64 beams between the inclination limits, `columns` azimuth bins."""

    position: tuple[float, float, float] = (1.43, 0.0, 2.18)
    beams: int = 64
    columns: int = 1024
    inclination_min: float = -0.3075  # rad (about -17.6 deg, Waymo TOP)
    inclination_max: float = 0.0436  # rad (about +2.5 deg)
    max_range: float = 75.0  # m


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
