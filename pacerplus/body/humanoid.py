"""The MuJoCo humanoid, built in code with mujoco.MjSpec from the 24-joint skeleton.

One body per joint (depth-first, so MuJoCo's body order = skeleton order), a free root on the
Pelvis and three hinges per other joint about its local x, y, z (69 DoF, composed as the
intrinsic 'XYZ' Euler rotation). Collision shapes come from the skeleton yaml (density 1000 ->
about 70 kg). One position actuator per hinge (ctrl = target angle, rad) with the yaml's gains
and no force clamp (PHYSICS_NOTES.md: clamps blow the simulation up). Integrator implicitfast.

qpos layout per humanoid: [root xyz, root quat wxyz, 69 hinge angles], joint j (1..23) owning
hinges 3*(j-1)+0..2. Several humanoids can share one scene (`add_humanoid` with name prefixes).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.heightgrid import HeightGrid
from pacerplus.core.rotations import canonical, from_scipy, to_scipy
from pacerplus.body.skeleton import FOOT_JOINT_NAMES, SKELETON, Skeleton, a_pose_local_quat, geom_volume, standing_root_height

NUM_HINGES = 3 * (SKELETON.num_joints - 1)  # 69
QPOS_SIZE = 7 + NUM_HINGES  # 76
QVEL_SIZE = 6 + NUM_HINGES  # 75
HINGE_AXES = ("x", "y", "z")
EULER_SEQ = "XYZ"  # intrinsic: hinge x first, then y about the moved frame, then z
FOOT_JOINTS = FOOT_JOINT_NAMES

# Collision filtering: humanoid geoms only touch the terrain (no self or cross-humanoid contact).
_BODY_CONTYPE, _BODY_CONAFFINITY = 2, 1
_TERRAIN_CONTYPE, _TERRAIN_CONAFFINITY = 1, 2


@dataclass(frozen=True)
class Colors:
    """Per-part RGBA of a humanoid (the synthetic renderer varies these per pedestrian)."""

    skin: tuple[float, float, float, float] = (0.87, 0.70, 0.58, 1.0)
    shirt: tuple[float, float, float, float] = (0.20, 0.40, 0.75, 1.0)
    trousers: tuple[float, float, float, float] = (0.25, 0.25, 0.30, 1.0)
    shoes: tuple[float, float, float, float] = (0.10, 0.08, 0.06, 1.0)


def part_color_name(joint: str) -> str:
    """Which clothing colour a joint's geom wears: skin, shirt, trousers or shoes."""
    base = joint.split("_")[-1]
    if base in ("Ankle", "Toe"):
        return "shoes"
    if joint == "Pelvis" or base in ("Hip", "Knee"):
        return "trousers"
    if base in ("Torso", "Spine", "Chest", "Thorax", "Shoulder"):
        return "shirt"
    return "skin"  # Neck, Head, Elbow (forearm), Wrist, Hand


@dataclass(frozen=True)
class HumanoidOptions:
    armature: float = 0.01  # joint armature (kg m^2): stabilises implicitfast at 1/60-1/120 s
    joint_damping: float = 0.0  # passive damping per hinge (N m s/rad); the actuators' kv damp already
    total_mass: float | None = 70.0  # kg; sets one density for all geoms (None: use `density`)
    density: float = 1000.0  # kg/m^3 for every geom when total_mass is None (the yaml's shapes give ~53 kg)
    friction: float = 1.0  # sliding friction of the body geoms
    gain_scale: float = 1.0  # multiplies the yaml's kp and kd
    self_collision: bool = False  # body geoms collide with each other (and other humanoids)


def _geom_kwargs(geom: dict, density: float) -> dict:
    if "sphere" in geom:
        return dict(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[geom["sphere"], 0, 0], density=density)
    if "capsule" in geom:
        return dict(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=list(geom["capsule"]), size=[geom["r"], 0, 0], density=density)
    if "box" in geom:
        return dict(type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(geom["box"]["pos"]), size=list(geom["box"]["size"]), density=density)
    raise ValueError(f"unknown geom {geom}")


def body_density(options: "HumanoidOptions", skeleton: Skeleton = SKELETON) -> float:
    if options.total_mass is None:
        return options.density
    return options.total_mass / sum(geom_volume(g) for g in skeleton.geoms)


def add_humanoid(
    spec: mujoco.MjSpec,
    prefix: str = "",
    colors: Colors | None = None,
    options: HumanoidOptions | None = None,
    skeleton: Skeleton = SKELETON,
    root_pos: tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> mujoco.MjsBody:
    """Add one humanoid (bodies, joints, geoms, sites, actuators) whose names start with `prefix`."""
    colors = colors or Colors()
    opt = options or HumanoidOptions()
    density = body_density(opt, skeleton)
    bodies: list[mujoco.MjsBody] = []
    for j, name in enumerate(skeleton.names):
        parent = spec.worldbody if j == 0 else bodies[skeleton.parents[j]]
        pos = list(root_pos) if j == 0 else list(skeleton.offsets[j])
        body = parent.add_body(name=f"{prefix}{name}", pos=pos)
        bodies.append(body)
        if j == 0:
            body.add_freejoint(name=f"{prefix}root")
        else:
            limits = np.deg2rad(np.array(skeleton.limits_deg(j), float))
            for k, axis in enumerate(HINGE_AXES):
                ax = [0.0, 0.0, 0.0]
                ax[k] = 1.0
                body.add_joint(
                    name=f"{prefix}{name}_{axis}",
                    type=mujoco.mjtJoint.mjJNT_HINGE,
                    axis=ax,
                    range=list(limits[k]),
                    limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                    armature=opt.armature,
                    damping=opt.joint_damping,
                )
        rgba = list(getattr(colors, part_color_name(name)))
        g = body.add_geom(name=f"{prefix}{name}_geom", rgba=rgba, friction=[opt.friction, 0.005, 0.0001], **_geom_kwargs(skeleton.geoms[j], density))
        if not opt.self_collision:
            g.contype, g.conaffinity = _BODY_CONTYPE, _BODY_CONAFFINITY
        if name in FOOT_JOINTS:
            box = skeleton.geoms[j]["box"]
            sole = [box["pos"][0], box["pos"][1], box["pos"][2] - box["size"][2]]
            body.add_site(name=f"{prefix}{name}_sole", pos=sole, size=[0.01, 0, 0], rgba=[1, 0, 0, 0])
    for j in range(1, skeleton.num_joints):
        kp, kd = skeleton.gains[j] * opt.gain_scale
        limits = np.deg2rad(np.array(skeleton.limits_deg(j), float))
        for k, axis in enumerate(HINGE_AXES):
            jname = f"{prefix}{skeleton.names[j]}_{axis}"
            act = spec.add_actuator(name=f"{jname}_act", target=jname, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            act.set_to_position(kp=float(kp), kv=float(kd))
            act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE  # targets clipped to the joint range
            act.ctrlrange = list(limits[k])
    return bodies[0]


MAX_TERRAIN_BOXES = 64  # a grid made of at most this many flat rectangles is built from boxes, not a heightfield
FLAT_TOLERANCE = 1e-4  # m: cells whose heights agree to this are one flat rectangle


def flat_rectangles(heights: np.ndarray, tol: float = FLAT_TOLERANCE, limit: int = MAX_TERRAIN_BOXES) -> list[tuple[int, int, int, int, float]] | None:
    """Cover a height grid [ny, nx] with rectangles of equal height (greedy: widest run along x,
    then as many rows as match): [(row0, row1, col0, col1, height)], end-exclusive; None when it
    takes more than `limit` (a grid that is not piecewise flat)."""
    h = np.asarray(heights, float)
    level = np.round(h / tol).astype(np.int64)
    done = np.zeros(h.shape, bool)
    rects: list[tuple[int, int, int, int, float]] = []
    ny, nx = h.shape
    for i in range(ny):
        for j in range(nx):
            if done[i, j]:
                continue
            j1 = j + 1
            while j1 < nx and not done[i, j1] and level[i, j1] == level[i, j]:
                j1 += 1
            i1 = i + 1
            while i1 < ny and not done[i1, j:j1].any() and (level[i1, j:j1] == level[i, j]).all():
                i1 += 1
            done[i:i1, j:j1] = True
            rects.append((i, i1, j, j1, float(h[i:i1, j:j1].mean())))
            if len(rects) > limit:
                return None
    return rects


def add_terrain(spec: mujoco.MjSpec, terrain: HeightGrid | None = None, name: str = "terrain", base_depth: float = 0.5) -> None:
    """Add the ground: an infinite plane at z = 0; boxes, one per flat rectangle, where the
    HeightGrid is piecewise flat (`flat_rectangles`: synthetic curbs, the flat fallback); else a
    MuJoCo hfield sampled at the grid's cell centres.

    Boxes because MuJoCo's box-against-heightfield contacts (general convex collision with the
    grid's prisms) let the feet slide more than box-against-box or box-against-plane ones: the
    benchmark's curb walk slides 3.9 mm/frame on a 2 cm heightfield and 3.0 on boxes, at 40 % of
    the CPU (docs/stages/simulate.md)."""
    tex = spec.add_texture(name=f"{name}_tex", type=mujoco.mjtTexture.mjTEXTURE_2D, builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
                           rgb1=[0.55, 0.55, 0.55], rgb2=[0.45, 0.45, 0.45], width=256, height=256)
    mat = spec.add_material(name=f"{name}_mat", texrepeat=[1, 1], texuniform=True)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name
    common = dict(contype=_TERRAIN_CONTYPE, conaffinity=_TERRAIN_CONAFFINITY, friction=[1.0, 0.005, 0.0001], material=mat.name)
    if terrain is None:
        spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], **common)
        return
    h = np.asarray(terrain.heights, float)
    ny, nx = h.shape
    if ny < 2 or nx < 2:
        raise ValueError("add_terrain: the height grid needs at least 2 x 2 cells")
    rects = flat_rectangles(h)
    if rects is not None:
        x0, y0, c = float(terrain.origin[0]), float(terrain.origin[1]), float(terrain.cell)
        for k, (i0, i1, j0, j1, top) in enumerate(rects):
            spec.worldbody.add_geom(
                name=name if k == 0 else f"{name}_{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[(j1 - j0) * c / 2, (i1 - i0) * c / 2, base_depth / 2],
                pos=[x0 + (j0 + j1) * c / 2, y0 + (i0 + i1) * c / 2, top - base_depth / 2], **common)
        return
    xs, ys = terrain.cell_centres()
    lo, hi = float(h.min()), float(h.max())
    elevation = max(hi - lo, 1e-3)
    spec.add_hfield(
        name=f"{name}_hfield",
        size=[(xs[-1] - xs[0]) / 2, (ys[-1] - ys[0]) / 2, elevation, base_depth],
        nrow=ny,
        ncol=nx,
        userdata=((h - lo) / elevation).astype(np.float32).ravel().tolist(),
    )
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_HFIELD,
        hfieldname=f"{name}_hfield",
        pos=[(xs[0] + xs[-1]) / 2, (ys[0] + ys[-1]) / 2, lo],
        **common,
    )


def new_scene_spec(terrain: HeightGrid | None = None, timestep: float = 1 / 120) -> mujoco.MjSpec:
    """An empty scene: options (implicitfast, timestep), light, ground (plane or hfield)."""
    spec = mujoco.MjSpec()
    spec.modelname = "pacerplus_scene"
    spec.compiler.degree = False
    spec.option.timestep = float(timestep)
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.worldbody.add_light(name="sun", pos=[0, 0, 6], dir=[0.3, 0.2, -1], type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, diffuse=[0.8, 0.8, 0.8], castshadow=False)
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.7, 0.9], rgb2=[0.95, 0.97, 1.0], width=64, height=64)
    add_terrain(spec, terrain)
    return spec


def build_humanoid_spec(
    terrain: HeightGrid | None = None,
    timestep: float = 1 / 120,
    colors: Colors | None = None,
    options: HumanoidOptions | None = None,
) -> mujoco.MjSpec:
    """One humanoid (no name prefix) on a flat plane or on `terrain`."""
    spec = new_scene_spec(terrain, timestep)
    add_humanoid(spec, "", colors, options)
    return spec


def build_humanoid(terrain: HeightGrid | None = None, timestep: float = 1 / 120, **kwargs) -> mujoco.MjModel:
    return build_humanoid_spec(terrain, timestep, **kwargs).compile()


# ---------------------------------------------------------------------------------------------
# State <-> motion frame


@dataclass(frozen=True)
class HumanoidIndex:
    """Where one (prefixed) humanoid lives inside a compiled model."""

    qpos_adr: int  # first qpos of the free root
    qvel_adr: int
    body_ids: np.ndarray  # [24] body id per skeleton joint
    act_ids: np.ndarray  # [69] actuator id per hinge

    @property
    def qpos_slice(self) -> slice:
        return slice(self.qpos_adr, self.qpos_adr + QPOS_SIZE)

    @property
    def qvel_slice(self) -> slice:
        return slice(self.qvel_adr, self.qvel_adr + QVEL_SIZE)

    @property
    def foot_body_ids(self) -> np.ndarray:
        return self.body_ids[[SKELETON.index(n) for n in FOOT_JOINTS]]


def humanoid_index(model: mujoco.MjModel, prefix: str = "") -> HumanoidIndex:
    root = model.joint(f"{prefix}root")
    body_ids = np.array([model.body(f"{prefix}{n}").id for n in SKELETON.names])
    acts = [
        model.actuator(f"{prefix}{SKELETON.names[j]}_{a}_act").id for j in range(1, SKELETON.num_joints) for a in HINGE_AXES
    ]
    hinge0 = model.joint(f"{prefix}{SKELETON.names[1]}_x")
    if hinge0.qposadr[0] != root.qposadr[0] + 7:
        raise ValueError(f"humanoid {prefix!r}: hinges do not follow the root in qpos")
    return HumanoidIndex(int(root.qposadr[0]), int(root.dofadr[0]), body_ids, np.array(acts))


def foot_body_names(prefix: str = "") -> list[str]:
    return [f"{prefix}{n}" for n in FOOT_JOINTS]


def foot_site_names(prefix: str = "") -> list[str]:
    return [f"{prefix}{n}_sole" for n in FOOT_JOINTS]


def _hinge_limits() -> np.ndarray:
    """[23, 3, 2] hinge ranges (rad) of joints 1..23."""
    return np.deg2rad(np.array([SKELETON.limits_deg(j) for j in range(1, SKELETON.num_joints)], float))


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


def local_quat_to_hinges(local_quat: np.ndarray) -> np.ndarray:
    """[..., 24, 4] local rotations -> [..., 69] hinge angles (intrinsic XYZ Euler of joints 1..23).

    Every rotation has two XYZ Euler solutions, (x, y, z) and (x + pi, pi - y, z + pi); per joint
    the one inside (or least outside) the joint limits is taken, and over a sequence [T, 24, 4]
    ties go to the one closest to the previous frame, so hinge targets stay continuous (knees
    bent past 90 degrees would otherwise flip to x = z = 180 degrees).
    """
    lq = np.asarray(local_quat, float)
    lead = lq.shape[:-2]
    a = to_scipy(lq[..., 1:, :]).as_euler(EULER_SEQ).reshape(-1, SKELETON.num_joints - 1, 3)
    b = _wrap(np.stack([a[..., 0] + np.pi, np.pi - a[..., 1], a[..., 2] + np.pi], axis=-1))
    lim = _hinge_limits()
    def violation(e: np.ndarray) -> np.ndarray:
        return (np.maximum(lim[..., 0] - e, 0) + np.maximum(e - lim[..., 1], 0)).sum(-1)
    va, vb = violation(a), violation(b)
    out = np.where((vb < va - 1e-9)[..., None], b, a)
    tie = np.abs(va - vb) <= 1e-9
    for k in range(1, len(out)):
        prev = out[k - 1]
        da = np.abs(_wrap(a[k] - prev)).sum(-1)
        db = np.abs(_wrap(b[k] - prev)).sum(-1)
        pick_b = tie[k] & (db < da)
        out[k] = np.where(pick_b[:, None], b[k], out[k])
    return out.reshape(*lead, NUM_HINGES)


def hinges_to_local_quat(hinges: np.ndarray) -> np.ndarray:
    """[..., 69] hinge angles -> [..., 23, 4] local rotations of joints 1..23."""
    h = np.asarray(hinges, float)
    lead = h.shape[:-1]
    return from_scipy(Rotation.from_euler(EULER_SEQ, h.reshape(-1, 3)), lead + (SKELETON.num_joints - 1,))


def qpos_from_frame(root_pos: np.ndarray, local_quat: np.ndarray) -> np.ndarray:
    """[..., 76] qpos from root_pos [..., 3] and local_quat [..., 24, 4]."""
    root_pos = np.asarray(root_pos, float)
    local_quat = np.asarray(local_quat, float)
    return np.concatenate([root_pos, canonical(local_quat[..., 0, :]), local_quat_to_hinges(local_quat)], axis=-1)


def frame_from_qpos(qpos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(root_pos [..., 3], local_quat [..., 24, 4]) from qpos [..., 76]."""
    q = np.asarray(qpos, float)
    root_q = q[..., 3:7] / np.linalg.norm(q[..., 3:7], axis=-1, keepdims=True)
    local = np.concatenate([canonical(root_q)[..., None, :], hinges_to_local_quat(q[..., 7:QPOS_SIZE])], axis=-2)
    return q[..., :3].copy(), local


def set_state_from_frame(
    model: mujoco.MjModel, data: mujoco.MjData, clip, k: int, prefix: str = "", with_velocity: bool = True
) -> None:
    """Set qpos (and finite-difference qvel) of humanoid `prefix` from frame k of a MotionClip; runs mj_forward."""
    idx = humanoid_index(model, prefix)
    data.qpos[idx.qpos_slice] = qpos_from_frame(clip.root_pos[k], clip.local_quat[k])
    if with_velocity and clip.num_frames > 1:
        k0, k1 = (k, k + 1) if k + 1 < clip.num_frames else (k - 1, k)
        q0 = qpos_from_frame(clip.root_pos[k0], clip.local_quat[k0])
        q1 = qpos_from_frame(clip.root_pos[k1], clip.local_quat[k1])
        qvel = np.zeros(model.nv)
        mujoco.mj_differentiatePos(model, qvel, 1.0 / clip.fps, _full_qpos(model, data, idx, q0), _full_qpos(model, data, idx, q1))
        data.qvel[idx.qvel_slice] = qvel[idx.qvel_slice]
    else:
        data.qvel[idx.qvel_slice] = 0.0
    data.ctrl[idx.act_ids] = data.qpos[idx.qpos_adr + 7 : idx.qpos_adr + QPOS_SIZE]
    mujoco.mj_forward(model, data)


def _full_qpos(model: mujoco.MjModel, data: mujoco.MjData, idx: HumanoidIndex, q: np.ndarray) -> np.ndarray:
    full = data.qpos.copy()
    full[idx.qpos_slice] = q
    return full


def frame_from_state(model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(root_pos [3], local_quat [24, 4]) of humanoid `prefix` from the simulator state."""
    idx = humanoid_index(model, prefix)
    return frame_from_qpos(data.qpos[idx.qpos_slice])


def joint_positions_from_state(model: mujoco.MjModel, data: mujoco.MjData, prefix: str = "") -> np.ndarray:
    """[24, 3] world joint positions (body origins) after mj_kinematics/mj_forward."""
    return data.xpos[humanoid_index(model, prefix).body_ids].copy()


def standing_qpos(xy: tuple[float, float] = (0.0, 0.0), ground_z: float = 0.0, yaw: float = 0.0, arms_down: bool = True, clearance: float = 0.002) -> np.ndarray:
    """[76] qpos of an upright humanoid (A-pose or T-pose) with its soles `clearance` above `ground_z`."""
    lq = a_pose_local_quat() if arms_down else np.tile([1.0, 0, 0, 0], (SKELETON.num_joints, 1))
    lq = lq.copy()
    lq[0] = from_scipy(Rotation.from_euler("z", [yaw]))[0]
    z = ground_z + standing_root_height(lq) + clearance
    return qpos_from_frame(np.array([xy[0], xy[1], z]), lq)


def total_mass(model: mujoco.MjModel, prefix: str = "") -> float:
    return float(model.body_mass[humanoid_index(model, prefix).body_ids].sum())
