"""Presets: named lists of scenarios. `tiny` (tests), `demo` (README), `benchmark` (>= 12 scenarios).

The seed varies clothing, car colours, building heights and small offsets of the pedestrians'
paths; the layout of each scenario (what hides whom, which terrain) is fixed by its design.
`benchmark` also has honest sensors and people: a noisy LiDAR (spec.LidarNoise), each
pedestrian's own body (spec.BodyVariation) and patterned clothing; `tiny` and `demo` have none
of these (ideal LiDAR, every pedestrian the mean skeleton, flat colours).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from pacerplus.core.errors import InputError, UsageError
from pacerplus.synth.layout import ROAD_HALF, street_props, street_terrain
from pacerplus.synth.sensors import waymo_camera
from pacerplus.synth.spec import BodyVariation, EgoSpec, LidarNoise, LidarSpec, PedestrianSpec, Prop, Scenario

SIDEWALK_Y = ROAD_HALF + 1.0  # a walking line on the left sidewalk
ROAD_EDGE_Y = ROAD_HALF - 0.25  # walking along the road edge, beside parked cars


def _jitter(rng: np.random.Generator, peds: list[PedestrianSpec], amount: float = 0.25) -> tuple[PedestrianSpec, ...]:
    out = []
    for p in peds:
        dx = float(rng.uniform(-amount, amount))
        out.append(replace(p, path=tuple((x + dx, y) for x, y in p.path), palette_seed=int(rng.integers(1 << 30))))
    return tuple(out)


def _cams(names: tuple[str, ...]) -> tuple:
    return tuple(waymo_camera(n) for n in names)


def tiny(seed: int) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    x = (-2.0, 24.0)
    peds = _jitter(rng, [PedestrianSpec("ped_0", ((14.5, -SIDEWALK_Y), (17.0, -SIDEWALK_Y + 0.6)), speed=1.3)])
    return [Scenario(
        name="tiny", duration=2.0, terrain=street_terrain(x), props=street_props(x, seed, parked=((16.0, 1),)),
        pedestrians=peds, ego=EgoSpec(x0=0.0, speeds=((0.0, 2.0),)), cameras=_cams(("FRONT", "FRONT_LEFT")),
        lidar=LidarSpec(columns=512), width=320, height=214, terrain_kind="curb", occlusion="none",
        grid_extent=(-2.0, 22.0, -10.0, 10.0))]


def demo(seed: int) -> list[Scenario]:
    rng = np.random.default_rng(seed)
    x = (4.0, 44.0)
    peds = _jitter(rng, [
        # walks towards the ego along the right road edge, then waits: from the ego's camera a parked
        # car's cabin hides its lower legs at first, its legs up to ~0.8 m once it waits (from ~4 s)
        PedestrianSpec("ped_legs", ((28.5, -ROAD_EDGE_Y), (24.5, -ROAD_EDGE_Y)), speed=1.0),
        # stands on the left lane and waves at the car
        PedestrianSpec("ped_wave", ((22.0, 1.8), (21.5, 1.3)), speed=0.0, style="stand", gestures=(("wave", 0.8, 7.0),)),
        # crosses from the middle of the road (off the zebra crossing) and steps up the right curb
        PedestrianSpec("ped_curb", ((23.0, 1.2), (23.0, -8.0)), speed=1.3, start_time=0.3),
    ], amount=0.1)
    return [Scenario(
        name="demo", duration=8.0, terrain=street_terrain(x, crossing_x=31.0),
        props=street_props(x, seed, parked=((17.3, -1), (33.0, 1), (4.0, -1))),
        pedestrians=peds, ego=EgoSpec(x0=6.0, speeds=((0.0, 2.0), (2.0, 0.0), (8.0, 0.0))),
        cameras=_cams(("FRONT", "FRONT_LEFT", "FRONT_RIGHT")), lidar=LidarSpec(columns=1024),
        width=1280, height=854, terrain_kind="curb", occlusion="legs_behind_car", grid_extent=(4.0, 34.0, -9.0, 9.0),
        tags={"wave": "ped_wave", "legs_behind_car": "ped_legs", "curb_step": "ped_curb"})]


def _bench(name: str, peds: list[PedestrianSpec], rng: np.random.Generator, seed: int, terrain_kind: str = "flat",
           occlusion: str = "none", parked: tuple = (), extra: tuple[Prop, ...] = (), ego_speed: float = 0.0,
           crossing: float | None = None, slope: tuple | None = None, bump: float | None = None) -> Scenario:
    x = (0.0, 60.0)
    curb = 0.0 if terrain_kind == "flat" else 0.15
    return Scenario(
        name=name, duration=3.0, terrain=street_terrain(x, curb=curb, crossing_x=crossing, slope=slope, bump_x=bump),
        props=street_props(x, seed, parked=parked, extra=extra), pedestrians=_jitter(rng, peds, 0.15),
        ego=EgoSpec(x0=0.0, speeds=((0.0, ego_speed),)), cameras=_cams(("FRONT", "FRONT_LEFT")),
        lidar=LidarSpec(columns=1024, noise=LidarNoise()), width=640, height=427, terrain_kind=terrain_kind,
        occlusion=occlusion, grid_extent=(0.0, 50.0, -9.0, 9.0) if name == "far_small" else (0.0, 24.0, -9.0, 9.0),
        bodies=BodyVariation(), textured_clothing=True)


def _front_right_edge_y(x: float, ego: EgoSpec = EgoSpec(x0=0.0)) -> float:
    """World y of the right edge of the FRONT camera's view at world x (ego standing at ego.x0)."""
    cam = waymo_camera("FRONT")
    return float(ego.lane_y + cam.position[1] - np.tan(cam.hfov / 2) * (x - ego.x0 - cam.position[0]))


def benchmark(seed: int) -> list[Scenario]:
    """14 scenarios, 3 s each, the ego mostly stopped: every pedestrian is in the FRONT view."""
    rng = np.random.default_rng(seed)
    P = PedestrianSpec
    walk, edge = -SIDEWALK_Y, -ROAD_EDGE_Y  # right sidewalk walking line, right road edge
    return [
        _bench("walk_flat", [P("ped_0", ((14.0, walk), (20.0, walk)))], rng, seed, ego_speed=2.0),
        _bench("run_cross_flat", [P("ped_0", ((15.0, -6.0), (15.0, 6.0)), speed=3.2, style="run")], rng, seed),
        _bench("turn_flat", [P("ped_0", ((13.0, walk), (15.5, walk), (15.5, -2.5)))], rng, seed),
        _bench("stop_and_go", [P("ped_0", ((13.0, walk), (19.0, walk)), stops=((0.8, 1.0),))], rng, seed),
        _bench("wave_stand", [P("ped_0", ((14.0, -6.0), (14.0, -5.0)), speed=0.0, style="stand",
                                gestures=(("wave", 0.3, 2.8),))], rng, seed),
        _bench("phone_walk", [P("ped_0", ((19.0, walk), (13.0, walk)), gestures=(("phone", 0.0, 3.0),))], rng, seed,
               ego_speed=1.0),
        _bench("legs_behind_car", [P("ped_0", ((13.5, edge), (16.5, edge)), speed=1.0)], rng, seed, "curb",
               "legs_behind_car", parked=((8.8, -1),)),
        _bench("half_out_of_frame", [P("ped_0", ((12.2, _front_right_edge_y(12.2)), (8.6, _front_right_edge_y(8.6))))],
               rng, seed, "curb", "out_of_frame"),
        _bench("behind_pedestrian", [P("ped_front", ((9.0, 0.0), (8.0, -0.3)), speed=0.0, style="stand"),
                                     P("ped_back", ((15.0, -1.0), (15.0, 6.0)), speed=1.5)],
               rng, seed, "flat", "behind_pedestrian"),
        _bench("far_small", [P("ped_0", ((40.0, walk), (44.0, walk)))], rng, seed, "flat", "far"),
        _bench("curb_step_up", [P("ped_0", ((13.0, -3.5), (13.0, -8.5)), speed=1.3)], rng, seed, "curb"),
        _bench("slope_walk", [P("ped_0", ((11.5, walk), (15.5, walk)))], rng, seed, "slope", slope=(12.0, 5.0, 0.45)),
        _bench("slope_run_down", [P("ped_0", ((19.5, walk), (11.0, walk)), speed=2.8, style="run")], rng, seed,
               "slope", slope=(12.0, 5.0, 0.45)),
        _bench("crossing_group", [P("ped_0", ((12.5, -6.5), (12.5, 4.0))), P("ped_1", ((13.5, 3.0), (13.5, -6.0)), speed=1.1),
                                  P("ped_2", ((15.5, -6.2), (15.5, -5.2)), speed=0.0, style="stand",
                                    gestures=(("phone", 0.0, 3.0),))],
               rng, seed, "curb", "behind_pedestrian", crossing=13.0, bump=20.0, ego_speed=1.0),
    ]


PRESETS: dict[str, Callable[[int], list[Scenario]]] = {"tiny": tiny, "demo": demo, "benchmark": benchmark}


def preset_scenarios(name: str, seed: int, width: int | None = None, height: int | None = None) -> list[Scenario]:
    """The scenarios of a preset for a seed, optionally at another image size."""
    if name not in PRESETS:
        raise UsageError(f"--preset {name!r}: expected one of {', '.join(PRESETS)}")
    scenarios = PRESETS[name](int(seed))
    if width is not None or height is not None:
        scenarios = [replace(s, width=int(width or s.width), height=int(height or s.height)) for s in scenarios]
    return scenarios


def segment_name(preset: str, scenario: Scenario, seed: int) -> str:
    return f"synth_{preset}_{scenario.name}_seed{seed}"
