"""Occlusion flags come from the renderer's segmentation: a car between camera and legs hides them."""

from __future__ import annotations

from pathlib import Path

import pytest

from pacerplus.core.artefacts import read_npz
from pacerplus.body.skeleton import SKELETON
from pacerplus.io.waymo.reader import SegmentReader
from pacerplus.synth.generate import generate_segment
from pacerplus.synth.layout import street_terrain
from pacerplus.synth.sensors import waymo_camera
from pacerplus.synth.spec import EgoSpec, LidarSpec, PedestrianSpec, Prop, Scenario

LOWER = ["L_Knee", "R_Knee", "L_Ankle", "R_Ankle", "L_Toe", "R_Toe"]
UPPER = ["Head", "Neck", "L_Shoulder", "R_Shoulder"]


def _scenario(with_car: bool) -> Scenario:
    x = (-2.0, 20.0)
    car = (Prop("car", 7.0, -1.75, 0.0, colour=(0.2, 0.3, 0.7)),) if with_car else ()
    ped = PedestrianSpec("ped", ((10.0, -1.75), (9.0, -1.75)), speed=0.0, style="stand")
    return Scenario(name="occ", duration=0.2, terrain=street_terrain(x), props=car, pedestrians=(ped,),
                    ego=EgoSpec(x0=0.0, speeds=((0.0, 0.0),)), cameras=(waymo_camera("FRONT"),),
                    lidar=LidarSpec(columns=256), width=320, height=214, grid_extent=(0.0, 12.0, -3.0, 3.0))


@pytest.mark.parametrize("with_car", [True, False])
def test_legs_behind_a_car_are_flagged_occluded(tmp_path: Path, with_car: bool) -> None:
    generate_segment(_scenario(with_car), "occ", tmp_path, seed=0)
    vis, _ = read_npz(tmp_path / "ground_truth" / "occ" / "visibility" / "ped.npz")
    front = vis["visible"][:, 0]  # [T, 24]
    lower = front[:, SKELETON.indices(LOWER)]
    upper = front[:, SKELETON.indices(UPPER)]
    assert upper.all()
    assert (~lower).all() if with_car else lower.all()
    rows = SegmentReader(tmp_path, "occ").read("camera_hkp").to_pylist()
    assert len(rows) == 2
    p = "[CameraHumanKeypointsComponent].camera_keypoints[*]."
    for r in rows:
        occluded = dict(zip(r[p + "type"], r[p + "keypoint_2d.visibility.is_occluded"]))
        assert occluded[20] is False  # HEAD_CENTER
        assert occluded[1] is False  # NOSE: the pedestrian faces the camera
        for knee_or_ankle in (9, 10, 17, 18):
            assert occluded[knee_or_ankle] is with_car
