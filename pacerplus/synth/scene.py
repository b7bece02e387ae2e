"""Assemble a scenario's MuJoCo model: terrain, props, pedestrians, the ego body with its cameras."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.body.skeleton import SKELETON, Skeleton
from pacerplus.synth.looks import add_materials, add_sky_and_light
from pacerplus.synth.pedestrians import add_pedestrian, pedestrian_mocap_ids
from pacerplus.synth.props import add_props
from pacerplus.synth.sensors import fovy_degrees, mujoco_camera_quat
from pacerplus.synth.spec import Scenario
from pacerplus.synth.terrain import add_terrain

EGO_BODY = "ego"
OWNER_TERRAIN = -1
OWNER_PROP = -2


@dataclass
class Scene:
    """A compiled scenario: model, data, and who owns each geom."""

    model: mujoco.MjModel
    data: mujoco.MjData
    geom_owner: np.ndarray  # [ngeom] int: pedestrian index >= 0, OWNER_TERRAIN or OWNER_PROP
    geom_joint: np.ndarray  # [ngeom] int: skeleton joint index of a pedestrian shape, -1 otherwise
    ped_ids: tuple[str, ...]
    ped_mocap: np.ndarray  # [n_ped, 24] mocap indices
    ego_mocap: int
    camera_ids: dict[str, int]  # Waymo camera name -> MuJoCo camera id

    def ped_geoms(self, i: int) -> np.ndarray:
        return np.flatnonzero(self.geom_owner == i)

    def set_ego_pose(self, world_from_vehicle: np.ndarray) -> None:
        from scipy.spatial.transform import Rotation

        x, y, z, w = Rotation.from_matrix(world_from_vehicle[:3, :3]).as_quat()
        self.data.mocap_pos[self.ego_mocap] = world_from_vehicle[:3, 3]
        self.data.mocap_quat[self.ego_mocap] = [w, x, y, z]


def build_spec(scenario: Scenario, skeletons: list[Skeleton] | None = None) -> mujoco.MjSpec:
    """The scenario's MjSpec; pedestrians shaped as `skeletons` (default: every one the mean skeleton,
    which fits clips posed on it; generate passes each one's own body, motion.pedestrian_motions)."""
    if skeletons is None:
        skeletons = [SKELETON] * len(scenario.pedestrians)
    spec = mujoco.MjSpec()
    spec.modelname = f"synth_{scenario.name}"
    spec.visual.global_.offwidth = max(scenario.width, 64)
    spec.visual.global_.offheight = max(scenario.height, 64)
    spec.visual.map.znear = 0.01
    spec.visual.map.zfar = 500.0
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0  # no multisampling: 3-4x faster software rendering
    materials = add_materials(spec)
    add_sky_and_light(spec)
    add_terrain(spec, scenario.terrain, materials)
    add_props(spec, scenario.props, materials)
    for ped, skeleton in zip(scenario.pedestrians, skeletons):
        add_pedestrian(spec, ped.ped_id, ped.palette_seed, skeleton, textured=scenario.textured_clothing)
    ego = spec.worldbody.add_body(name=EGO_BODY, mocap=True)
    for cam in scenario.cameras:
        ego.add_camera(name=f"cam/{cam.name}", pos=list(cam.position), quat=mujoco_camera_quat(cam).tolist(),
                       fovy=fovy_degrees(cam, scenario.width, scenario.height))
    return spec


def build_scene(scenario: Scenario, skeletons: list[Skeleton] | None = None) -> Scene:
    model = build_spec(scenario, skeletons).compile()
    data = mujoco.MjData(model)
    ped_ids = tuple(p.ped_id for p in scenario.pedestrians)
    owner = np.full(model.ngeom, OWNER_PROP, dtype=int)
    joint = np.full(model.ngeom, -1, dtype=int)
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if name.startswith("terrain/"):
            owner[g] = OWNER_TERRAIN
        elif name.startswith("ped/"):
            owner[g] = ped_ids.index(name.split("/")[1])
            joint[g] = SKELETON.index(name.split("/")[2])
    ego_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, EGO_BODY)
    cams = {c.name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, f"cam/{c.name}") for c in scenario.cameras}
    ped_mocap = np.array([pedestrian_mocap_ids(model, p) for p in ped_ids], dtype=int).reshape(len(ped_ids), SKELETON.num_joints)
    return Scene(model=model, data=data, geom_owner=owner, geom_joint=joint, ped_ids=ped_ids, ped_mocap=ped_mocap,
                 ego_mocap=int(model.body_mocapid[ego_body]), camera_ids=cams)
