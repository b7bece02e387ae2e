"""The simulated humanoid as the simulate stage uses it: the body core's MjSpec model plus sensors.

Adds, without changing the body: world-position sensors on every body (joint positions, in
skeleton order) and the whole-body centre of mass. Everything else (bodies, hinges, position
actuators, terrain) comes from `pacerplus.body.humanoid`.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.rotations import from_euler, to_euler
from pacerplus.body.skeleton import FOOT_JOINT_NAMES, SKELETON
from pacerplus.body.feet import foot_boxes
from pacerplus.stages.simulate.settings import ContactSettings

N_HINGES = 69
FOOT_JOINTS = FOOT_JOINT_NAMES


@dataclass(frozen=True)
class SimModel:
    model: mujoco.MjModel
    body_ids: np.ndarray  # [24] MuJoCo body id of each skeleton joint
    foot_body_ids: np.ndarray  # [4] L_Ankle, L_Toe, R_Ankle, R_Toe
    foot_geom_ids: np.ndarray  # geoms on the foot bodies
    ground_geom_ids: np.ndarray  # geoms attached to the world body (floor / heightfield)
    sensor_joint_pos: slice  # sensordata slice: [24 * 3] body world positions
    sensor_com: slice  # sensordata slice: [3] whole-body centre of mass
    sensor_foot_points: slice  # sensordata slice: [4 feet, 5, 3] sole centre, then the 4 bottom corners of each foot box
    nstate: int

    @property
    def timestep(self) -> float:
        return float(self.model.opt.timestep)


def _humanoid_module():
    from pacerplus.body import humanoid

    return humanoid


PLAIN_CONTACT = ContactSettings(foot_friction=None)  # MuJoCo's solver defaults and the body's own friction


INTEGRATORS = {"implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST, "discrete": mujoco.mjtIntegrator.mjINT_DISCRETE}


def build_sim_model(terrain: HeightGrid | None, timestep: float, gain_scale: float = 1.0, humanoid_module=None,
                    contact: ContactSettings | None = None, armature: float | None = None,
                    leg_armature: float | None = None, integrator: str = "implicitfast") -> SimModel:
    """Compile the humanoid (on `terrain`, or flat ground; PD gains x `gain_scale`; hinge armature
    `armature` kg m^2, None = the body core's default; `leg_armature` for the hip, knee, ankle and
    toe hinges, None = the same as the others; MuJoCo `integrator`, a key of INTEGRATORS) with the
    stage's sensors added."""
    if integrator not in INTEGRATORS:
        raise ValueError(f"unknown integrator {integrator!r}: expected one of {sorted(INTEGRATORS)}")
    hm = humanoid_module or _humanoid_module()
    if gain_scale == 1.0 and armature is None:
        spec = hm.build_humanoid_spec(terrain=terrain, timestep=timestep)
    else:
        extra = {} if armature is None else {"armature": float(armature)}
        spec = hm.build_humanoid_spec(terrain=terrain, timestep=timestep, options=hm.HumanoidOptions(gain_scale=gain_scale, **extra))
    spec.option.integrator = INTEGRATORS[integrator]
    contact = contact or PLAIN_CONTACT
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if contact.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = float(contact.impratio)
    spec.option.noslip_iterations = int(contact.noslip_iterations)
    for name in SKELETON.names:
        spec.add_sensor(name=f"pp_pos_{name}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                        objtype=mujoco.mjtObj.mjOBJ_XBODY, objname=name)
    spec.add_sensor(name="pp_com", type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
                    objtype=mujoco.mjtObj.mjOBJ_BODY, objname=SKELETON.names[0])
    _add_foot_point_sensors(spec)
    model = spec.compile()
    if leg_armature is not None:
        model.dof_armature[leg_dofs(model)] = float(leg_armature)
    body_ids = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, n) for n in SKELETON.names])
    if (body_ids < 0).any():
        raise RuntimeError("humanoid model lacks a body named after a skeleton joint")
    foot_ids = body_ids[[SKELETON.index(n) for n in FOOT_JOINTS]]
    foot_geoms = np.flatnonzero(np.isin(model.geom_bodyid, foot_ids))
    if contact.foot_friction is not None:
        model.geom_friction[foot_geoms, 0] = float(contact.foot_friction)
    ground = np.flatnonzero(model.geom_bodyid == 0)
    adr = model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "pp_pos_Pelvis")]
    com_adr = model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, "pp_com")]
    nstate = mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    check_no_external_actuation(model)
    feet_adr = model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"pp_foot_{FOOT_JOINTS[0]}_0")]
    return SimModel(model, body_ids, foot_ids, foot_geoms, ground,
                    slice(adr, adr + 72), slice(com_adr, com_adr + 3),
                    slice(feet_adr, feet_adr + 3 * FOOT_POINTS * len(FOOT_JOINTS)), nstate)


FOOT_POINTS = 5  # per foot box: the sole centre and the four bottom corners


def foot_box_points() -> np.ndarray:
    """[4, 5, 3] per foot body (FOOT_JOINTS order): its box's sole centre and bottom corners, in the body frame."""
    centre, half = foot_boxes()
    bottom = centre - half * [0.0, 0.0, 1.0]
    corners = [bottom + half * [sx, sy, 0.0] for sx in (-1, 1) for sy in (-1, 1)]
    return np.stack([bottom, *corners], axis=1)


def _add_foot_point_sensors(spec: mujoco.MjSpec) -> None:
    """World-position sensors on sites at each foot box's sole centre and bottom corners (the
    evaluate stage's foot points: FS moves the sole centre while the lowest corner is down)."""
    for name, points in zip(FOOT_JOINTS, foot_box_points()):
        body = spec.body(name)
        for i, p in enumerate(points):
            body.add_site(name=f"pp_foot_{name}_{i}", pos=p.tolist(), size=[0.005, 0.005, 0.005], group=5)
            spec.add_sensor(name=f"pp_foot_{name}_{i}", type=mujoco.mjtSensor.mjSENS_FRAMEPOS,
                            objtype=mujoco.mjtObj.mjOBJ_SITE, objname=f"pp_foot_{name}_{i}")


def integrator_name(model: mujoco.MjModel) -> str:
    """The INTEGRATORS key of the model's integrator."""
    return next(k for k, v in INTEGRATORS.items() if int(v) == int(model.opt.integrator))


def leg_dofs(model: mujoco.MjModel) -> np.ndarray:
    """Dof indices of the hinges of the hip, knee, ankle and toe joints (both legs)."""
    legs = {SKELETON.names[j] for j in SKELETON.parts["lower"]} - {SKELETON.names[0]}
    joints = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
              and (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or "").rsplit("_", 1)[0] in legs]
    return model.jnt_dofadr[joints]


def check_no_external_actuation(model: mujoco.MjModel) -> None:
    """Raise if any actuator drives the free root (only the 69 hinges may be actuated)."""
    root_dofs = set(range(6))
    for a in range(model.nu):
        if model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            raise RuntimeError(f"actuator {a} is not a joint actuator")
        jnt = model.actuator_trnid[a, 0]
        if model.jnt_type[jnt] == mujoco.mjtJoint.mjJNT_FREE or model.jnt_dofadr[jnt] in root_dofs:
            raise RuntimeError(f"actuator {a} drives the root joint: not allowed")
    if model.nu != N_HINGES:
        raise RuntimeError(f"expected {N_HINGES} hinge actuators, found {model.nu}")


def hinge_angles(local_quat: np.ndarray) -> np.ndarray:
    """[..., 69] hinge angles (x, y, z per joint 1..23, intrinsic) from local rotations [..., 24, 4].

    The plain XYZ Euler solution (y within +-90 degrees), frame by frame: a knee bent past 90 degrees
    comes out as x = z = 180 degrees (a known fault). The limit-aware branch of the body's
    `local_quat_to_hinges` fixed that but made the demo worse (masked MPJPE 164 -> 206 mm, 0 -> 41 fall
    frames: on perceived references it picks other branches for hips, ankles and wrists too, and flips
    between them from frame to frame), so it was withdrawn (docs/stages/simulate.md).
    """
    lq = np.asarray(local_quat, float)[..., 1:, :]
    return to_euler("XYZ", lq).reshape(lq.shape[:-2] + (N_HINGES,))


def local_quat_from_hinges(root_quat: np.ndarray, hinges: np.ndarray) -> np.ndarray:
    """[..., 24, 4] local rotations from the root quaternion [..., 4] and hinge angles [..., 69]."""
    h = np.asarray(hinges, float)
    lq = from_euler("XYZ", h.reshape(h.shape[:-1] + (23, 3)))
    return np.concatenate([np.asarray(root_quat, float)[..., None, :], lq], axis=-2)


def qpos_from_pose(root_pos: np.ndarray, local_quat: np.ndarray) -> np.ndarray:
    """[..., 76] qpos from a root position and local rotations (qpos layout of docs/INTERFACES.md)."""
    lq = np.asarray(local_quat, float)
    return np.concatenate([np.asarray(root_pos, float), lq[..., 0, :], hinge_angles(lq)], axis=-1)
