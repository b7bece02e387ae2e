"""The policy's observation, as vectorised numpy over a batch of B humanoid states.

Everything is expressed in the *heading frame* of the simulated pelvis: origin at the pelvis,
x along its forward axis projected on the ground, z up. Rotating and translating the whole world
(humanoid, reference and terrain) about z leaves the observation unchanged.

Layout (`LAYOUT`, name -> shape; `SLICES`, name -> slice of the flat vector; `OBS_DIM` in all):

| name | shape | what |
|---|---|---|
| root_height | 1 | pelvis height above the terrain under it (m) |
| root_rot | 6 | pelvis rotation (tilt; yaw is removed), 6D = first two matrix columns |
| body_pos | 23 x 3 | bodies 1..23 relative to the pelvis |
| body_rot | 23 x 6 | bodies 1..23 rotations, 6D |
| body_vel | 24 x 3 | body linear velocities (m/s) |
| body_angvel | 24 x 3 | body angular velocities (rad/s) |
| hinge_pos | 69 | hinge angles (rad) |
| hinge_vel | 69 | hinge rates (rad/s) |
| future_root | 10 x 2 | reference root xy 0.5, 1.0, ... 5.0 s ahead, relative to the pelvis |
| root_target | 3 | reference root now minus the pelvis |
| root_target_rot | 6 | reference pelvis rotation, 6D |
| root_target_vel | 3 | reference root velocity |
| ref_pos | 24 x 3 | reference joints relative to the reference root (0 where mask = 0) |
| ref_pos_diff | 24 x 3 | reference joint minus simulated joint (0 where mask = 0) |
| ref_rot | 24 x 6 | reference joint rotations, 6D (0 where mask = 0) |
| mask | 24 | 1 = the joint's reference is trusted |
| nominal_offset | 69 | nominal PD targets (see `actions`) minus the hinge angles, wrapped to [-pi, pi) |
| height_map | 11 x 11 | terrain height minus the height under the pelvis, 0.1 m grid (row = y, col = x) |
| foot_contact | 2 | reference left / right foot in contact |

The trajectory terms (root_target*, future_root) are never masked: the root trajectory is always
tracked. The shard stores raw states, so this layout can change without recollecting.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from pacerplus.core.errors import InputError
from pacerplus.core.heightgrid import HeightGrid
from pacerplus.stages.simulate.interface import Goal
from pacerplus.stages.simulate.model import SimModel
from pacerplus.stages.simulate.search import bilinear_height
from pacerplus.stages.simulate.target import TrackingTarget

N_JOINTS = 24
N_HINGES = 69
N_FUTURE = 10
FUTURE_DT = 0.5  # s between future root points
MAP_SIZE = 11
MAP_CELL = 0.1  # m

LAYOUT: tuple[tuple[str, tuple[int, ...]], ...] = (
    ("root_height", (1,)),
    ("root_rot", (6,)),
    ("body_pos", (N_JOINTS - 1, 3)),
    ("body_rot", (N_JOINTS - 1, 6)),
    ("body_vel", (N_JOINTS, 3)),
    ("body_angvel", (N_JOINTS, 3)),
    ("hinge_pos", (N_HINGES,)),
    ("hinge_vel", (N_HINGES,)),
    ("future_root", (N_FUTURE, 2)),
    ("root_target", (3,)),
    ("root_target_rot", (6,)),
    ("root_target_vel", (3,)),
    ("ref_pos", (N_JOINTS, 3)),
    ("ref_pos_diff", (N_JOINTS, 3)),
    ("ref_rot", (N_JOINTS, 6)),
    ("mask", (N_JOINTS,)),
    ("nominal_offset", (N_HINGES,)),
    ("height_map", (MAP_SIZE, MAP_SIZE)),
    ("foot_contact", (2,)),
)
MASKED = ("ref_pos", "ref_pos_diff", "ref_rot")  # per-joint blocks zeroed where the mask is 0


def _slices() -> dict[str, slice]:
    out, i = {}, 0
    for name, shape in LAYOUT:
        n = int(np.prod(shape))
        out[name] = slice(i, i + n)
        i += n
    return out


SLICES: dict[str, slice] = _slices()
OBS_DIM: int = max(s.stop for s in SLICES.values())

Ground = Callable[[np.ndarray], np.ndarray]  # world xy [N, 2] -> terrain z [N]


@dataclass(frozen=True)
class BodyState:
    """World-frame kinematics of B simulated humanoids."""

    root_pos: np.ndarray  # [B, 3]
    root_quat: np.ndarray  # [B, 4] wxyz
    hinge: np.ndarray  # [B, 69]
    hinge_vel: np.ndarray  # [B, 69]
    body_pos: np.ndarray  # [B, 24, 3] body frame origins (skeleton order)
    body_quat: np.ndarray  # [B, 24, 4]
    body_vel: np.ndarray  # [B, 24, 3] linear velocity of the body origin
    body_angvel: np.ndarray  # [B, 24, 3]


@dataclass(frozen=True)
class RefFrames:
    """One reference frame per humanoid of the batch (world frame)."""

    root_pos: np.ndarray  # [B, 3]
    root_quat: np.ndarray  # [B, 4]
    root_vel: np.ndarray  # [B, 3]
    root_future: np.ndarray  # [B, 10, 3]
    joint_pos: np.ndarray  # [B, 24, 3]
    joint_rot: np.ndarray  # [B, 24, 4]
    mask: np.ndarray  # [B, 24] bool
    nominal: np.ndarray  # [B, 69] nominal PD targets
    foot_contact: np.ndarray  # [B, 2]


def body_state(sim: SimModel, states: np.ndarray, data: mujoco.MjData | None = None) -> BodyState:
    """Kinematics of full-physics states [B, nstate] (MuJoCo forward kinematics and body velocities)."""
    states = np.atleast_2d(states)
    nq, nv = sim.model.nq, sim.model.nv
    return body_state_from_qpos(sim, states[:, 1:1 + nq], states[:, 1 + nq:1 + nq + nv], data)


def body_state_from_qpos(sim: SimModel, qpos: np.ndarray, qvel: np.ndarray, data: mujoco.MjData | None = None) -> BodyState:
    """Kinematics of B humanoids from qpos [B, 76] and qvel [B, 75] (what a Controller's Observation holds)."""
    m = sim.model
    d = data or mujoco.MjData(m)
    qpos_in, qvel_in = np.atleast_2d(qpos), np.atleast_2d(qvel)
    B = qpos_in.shape[0]
    ids = sim.body_ids
    pos, quat, cvel, com = (np.empty((B, N_JOINTS, 3)), np.empty((B, N_JOINTS, 4)), np.empty((B, N_JOINTS, 6)), np.empty((B, N_JOINTS, 3)))
    for b in range(B):
        d.qpos[:], d.qvel[:] = qpos_in[b], qvel_in[b]
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        pos[b], quat[b], cvel[b] = d.xpos[ids], d.xquat[ids], d.cvel[ids]
        com[b] = d.subtree_com[m.body_rootid[ids]]
    ang = cvel[..., :3]
    lin = cvel[..., 3:] + np.cross(ang, pos - com)  # cvel is about the subtree centre of mass of the body's root
    return BodyState(qpos_in[:, :3].astype(float), qpos_in[:, 3:7].astype(float), qpos_in[:, 7:].astype(float),
                     qvel_in[:, 6:].astype(float), pos, quat, lin, ang)


def reference_frames(target: TrackingTarget, frames: np.ndarray, nominal: np.ndarray) -> RefFrames:
    """The reference at `frames` [B] (`nominal` [B, 69]: the nominal targets, `actions.nominal_ctrl`)."""
    k = np.clip(np.asarray(frames, int), 0, target.num_frames - 1)
    steps = np.round(np.arange(1, N_FUTURE + 1) * FUTURE_DT * target.fps).astype(int)
    fut = np.clip(k[:, None] + steps[None], 0, target.num_frames - 1)
    return RefFrames(target.root_pos[k], target.root_quat[k], target.root_vel[k], target.root_pos[fut],
                     target.joint_pos[k], target.joint_rot[k], target.mask[k], np.asarray(nominal, float),
                     target.foot_contact[k])


def reference_from_goal(goal: Goal, lead: np.ndarray, batch: int = 1) -> RefFrames:
    """The RefFrames of one Goal (the frame every state of a Controller batch shares), repeated `batch` times."""
    rep = lambda a: np.repeat(np.asarray(a, float)[None], batch, axis=0)  # noqa: E731
    return RefFrames(rep(goal.root_pos), rep(goal.root_quat), rep(goal.root_vel), rep(goal.root_future[:N_FUTURE]),
                     rep(goal.joint_pos), rep(goal.joint_rot), np.repeat(np.asarray(goal.mask, bool)[None], batch, axis=0),
                     rep(goal.hinge_ref + lead * goal.hinge_vel), rep(goal.foot_contact))


def terrain_ground(terrain: HeightGrid | None) -> Ground:
    """The terrain as a Ground function (flat z = 0 without one), the search's bilinear rule."""
    if terrain is None:
        return lambda xy: np.zeros(np.asarray(xy).shape[0])
    return lambda xy: bilinear_height(terrain, np.asarray(xy, float))


# -- rotation helpers (closed form, wxyz) ----------------------------------------------------------
def _yaw(q: np.ndarray) -> np.ndarray:
    w, x, y, z = (q[..., i] for i in range(4))
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))  # heading of the body x axis


def _cols6(q: np.ndarray) -> np.ndarray:
    """[..., 6] first two columns of the rotation matrices of unit quaternions [..., 4] (wxyz)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = np.empty(q.shape[:-1] + (6,))
    out[..., 0] = 1 - 2 * (y * y + z * z)
    out[..., 1] = 2 * (x * y + w * z)
    out[..., 2] = 2 * (x * z - w * y)
    out[..., 3] = 2 * (x * y - w * z)
    out[..., 4] = 1 - 2 * (x * x + z * z)
    out[..., 5] = 2 * (y * z + w * x)
    return out


def _to_heading(v: np.ndarray, c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """World vectors [B, N, 3k] (k triples per row) rotated by -yaw about z (c, s = cos, sin of yaw, [B, 1])."""
    out = v.copy()
    x, y = v[..., 0::3], v[..., 1::3]
    out[..., 0::3] = c[..., None] * x + s[..., None] * y
    out[..., 1::3] = c[..., None] * y - s[..., None] * x
    return out


def observe(body: BodyState, ref: RefFrames, ground: Ground) -> np.ndarray:
    """[B, OBS_DIM] observations (float64; see the module table)."""
    B = body.root_pos.shape[0]
    yaw = _yaw(body.root_quat)
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    root = body.root_pos
    g_root = ground(root[:, :2])
    m = np.asarray(ref.mask, float)
    # every world vector in one batch: [B, 131, 3]
    vecs = np.concatenate([
        body.body_pos[:, 1:] - root[:, None], body.body_vel, body.body_angvel, ref.root_future - root[:, None],
        (ref.root_pos - root)[:, None], ref.root_vel[:, None], ref.joint_pos - ref.root_pos[:, None],
        ref.joint_pos - body.body_pos], axis=1)
    vh = _to_heading(vecs, c, s)
    # every rotation in one batch: [B, 49, 6] (a rotation's columns are vectors: rotate both)
    quats = np.concatenate([body.root_quat[:, None], body.body_quat[:, 1:], ref.root_quat[:, None], ref.joint_rot], axis=1)
    quats = quats / np.linalg.norm(quats, axis=-1, keepdims=True)
    rh = _to_heading(_cols6(quats), c, s)
    J = N_JOINTS
    i = np.cumsum([0, J - 1, J, J, N_FUTURE, 1, 1, J, J])
    parts: dict[str, np.ndarray] = {
        "root_height": (root[:, 2] - g_root)[:, None], "root_rot": rh[:, 0], "body_pos": vh[:, i[0]:i[1]],
        "body_rot": rh[:, 1:J], "body_vel": vh[:, i[1]:i[2]], "body_angvel": vh[:, i[2]:i[3]],
        "hinge_pos": body.hinge, "hinge_vel": body.hinge_vel, "future_root": vh[:, i[3]:i[4], :2],
        "root_target": vh[:, i[4]], "root_target_rot": rh[:, J], "root_target_vel": vh[:, i[5]],
        "ref_pos": vh[:, i[6]:i[7]] * m[..., None], "ref_pos_diff": vh[:, i[7]:i[8]] * m[..., None],
        "ref_rot": rh[:, J + 1:] * m[..., None], "mask": m,
        "nominal_offset": (ref.nominal - body.hinge + np.pi) % (2 * np.pi) - np.pi,
        "foot_contact": np.asarray(ref.foot_contact, float),
    }
    c3, s3 = c[:, :, None], s[:, :, None]
    wx = root[:, 0, None, None] + c3 * _GX - s3 * _GY
    wy = root[:, 1, None, None] + s3 * _GX + c3 * _GY
    hm = ground(np.stack([wx, wy], -1).reshape(-1, 2)).reshape(B, MAP_SIZE, MAP_SIZE)
    parts["height_map"] = hm - g_root[:, None, None]
    return np.concatenate([parts[name].reshape(B, -1) for name, _ in LAYOUT], axis=1)


_AX = (np.arange(MAP_SIZE) - (MAP_SIZE - 1) / 2) * MAP_CELL
_GX, _GY = np.meshgrid(_AX, _AX, indexing="xy")  # height map grid in the heading frame [row = y, col = x]


def layout_signature() -> list[list[Any]]:
    """[[name, size], ...]: what a saved normaliser / model was built for."""
    return [[name, int(np.prod(shape))] for name, shape in LAYOUT]


class ObsNormalizer:
    """Running mean / std of observations (Chan's parallel update); saved and loaded with the model.

    `normalize(x)` = clip((x - mean) / max(std, min_std), -clip, clip); features that never vary
    (e.g. the height map on flat ground) get std `min_std` and stay near 0.
    """

    def __init__(self, dim: int = OBS_DIM, clip: float = 5.0, min_std: float = 1e-2):
        self.dim, self.clip, self.min_std = int(dim), float(clip), float(min_std)
        self.mean = np.zeros(self.dim)
        self.var = np.ones(self.dim)
        self.count = 0.0

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, float).reshape(-1, self.dim)
        n = x.shape[0]
        if n == 0:
            return
        mean_b, var_b = x.mean(axis=0), x.var(axis=0)
        if self.count == 0:
            self.mean, self.var, self.count = mean_b, var_b, float(n)
            return
        total = self.count + n
        delta = mean_b - self.mean
        m2 = self.var * self.count + var_b * n + delta ** 2 * self.count * n / total
        self.mean = self.mean + delta * n / total
        self.var = m2 / total
        self.count = total

    @property
    def std(self) -> np.ndarray:
        return np.maximum(np.sqrt(self.var), self.min_std)

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(x, float) - self.mean) / self.std, -self.clip, self.clip)

    __call__ = normalize

    def state_dict(self) -> dict[str, Any]:
        return {"mean": self.mean.copy(), "var": self.var.copy(), "count": float(self.count), "clip": self.clip,
                "min_std": self.min_std, "layout": layout_signature()}

    @classmethod
    def from_state_dict(cls, d: dict[str, Any], source: str = "normalizer") -> "ObsNormalizer":
        mean = np.asarray(d["mean"], float)
        layout = d.get("layout")
        if layout is not None and [list(x) for x in layout] != layout_signature():
            raise InputError(f"{source}: built for another observation layout ({len(mean)} dims, this code has {OBS_DIM})")
        n = cls(len(mean), float(d["clip"]), float(d["min_std"]))
        n.mean, n.var, n.count = mean, np.asarray(d["var"], float), float(d["count"])
        return n

    def save(self, path: str | Path) -> Path:
        from pacerplus.core.artefacts import write_npz

        sd = self.state_dict()
        return write_npz(path, meta={"clip": sd["clip"], "min_std": sd["min_std"], "count": sd["count"], "layout": sd["layout"]},
                         mean=sd["mean"], var=sd["var"])

    @classmethod
    def load(cls, path: str | Path) -> "ObsNormalizer":
        from pacerplus.core.artefacts import read_npz

        arrays, meta = read_npz(path)
        if "mean" not in arrays or "var" not in arrays:
            raise InputError(f"{path}: not an observation normaliser (expected arrays 'mean' and 'var')")
        return cls.from_state_dict({**meta, "mean": arrays["mean"], "var": arrays["var"]}, str(path))


__all__ = ["BodyState", "Ground", "LAYOUT", "MASKED", "OBS_DIM", "ObsNormalizer", "RefFrames", "SLICES", "body_state",
           "body_state_from_qpos", "layout_signature", "observe", "reference_frames", "reference_from_goal", "terrain_ground"]
