"""Every preset scenario puts its pedestrians where the cameras look (layout + camera model, no rendering)."""

from __future__ import annotations

import numpy as np
import pytest

from pacerplus.synth.framing import framed_any, scenario_framing
from pacerplus.synth.presets import ROAD_EDGE_Y, SIDEWALK_Y, _bench, benchmark, demo
from pacerplus.synth.spec import PedestrianSpec

MOST_FRAMES = 0.8  # share of log frames in which a pedestrian must be framed by some camera


@pytest.mark.parametrize("seed", [0, 5])
def test_benchmark_pedestrians_are_framed_most_of_the_time(seed: int) -> None:
    for sc in benchmark(seed):
        framings = scenario_framing(sc)
        for ped in sc.pedestrians:
            share = framed_any(framings, ped.ped_id).mean()
            if sc.occlusion == "out_of_frame":  # meant to be cut by FRONT's image edge: partly inside, most frames
                (front,) = [f for f in framings if f.ped_id == ped.ped_id and f.camera == "FRONT"]
                cut = np.mean((front.joints_inside > 0.2) & (front.joints_inside < 0.9))
                assert cut >= MOST_FRAMES and share < 0.5, (sc.name, ped.ped_id, cut, share)
            else:
                assert share >= MOST_FRAMES, (sc.name, ped.ped_id, share)


def test_demo_pedestrians_are_in_front_and_tall_enough() -> None:
    (sc,) = demo(0)
    framings = [f for f in scenario_framing(sc) if f.camera == "FRONT"]
    for f in framings:
        assert f.framed_share() >= MOST_FRAMES, (f.ped_id, f.framed_share())
        # head centre to toes; the full body (hair to soles) is ~10% taller: ~150 px for ped_legs
        assert np.median(f.height_px[f.framed()]) >= 130.0, (f.ped_id, np.median(f.height_px[f.framed()]))


def test_framing_catches_pedestrians_beside_the_front_view() -> None:
    """The first benchmark layout: stop_and_go / wave_stand stood right of FRONT's field of view while
    the ego drove on at 2 m/s (no right camera), so they were never seen; the check must say so."""
    rng = np.random.default_rng(0)
    old = [
        _bench("stop_and_go", [PedestrianSpec("ped_0", ((10.0, -SIDEWALK_Y), (17.0, -SIDEWALK_Y)), stops=((1.0, 1.0),))],
               rng, 0, ego_speed=2.0),
        _bench("wave_stand", [PedestrianSpec("ped_0", ((11.0, -SIDEWALK_Y), (10.5, -SIDEWALK_Y + 0.5)), speed=0.0,
                                             style="stand", gestures=(("wave", 0.3, 2.8),))], rng, 0, ego_speed=2.0),
        _bench("edge_far_right", [PedestrianSpec("ped_0", ((6.0, -ROAD_EDGE_Y - 3.0), (7.0, -ROAD_EDGE_Y - 3.0)))], rng, 0),
    ]
    for sc in old:
        assert framed_any(scenario_framing(sc), "ped_0").mean() < 0.1, sc.name
