"""Training windows for the lifter: the motion library seen through random virtual cameras.

`build_bank` turns corpus items of the policy corpus (procedural walks, runs, turns, stops,
gestures, standing, curbs and ramps, and the shipped DeepMimic clips; pacerplus/policy/corpus.py)
into a MotionBank: per 30 Hz frame the root position and every joint's world rotation.
`sample_windows` draws a batch from a numpy generator: per window a clip and a centre frame, a
body with randomly scaled bones, a camera (distance, height, yaw all round, pitch, roll, field of
view, image size, principal point, translation), the 24 joints projected at 10 Hz (W frames), a
person box, keypoint noise and outliers, confidences as BlazePose gives them (high when seen,
lower on limbs behind the body, 0 outside the image) and occlusion (keypoints and whole frames
dropped, a body part hidden for a while: confidence 0 or a low-confidence guess; whole frames where
the keypoint model fails), boxes clipped at the image border as label boxes are. Inputs are
normalised by `geometry.normalise`; targets are the centre frame's root-relative joint positions
and joint rotations in its box's model frame (`geometry` docstring).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pacerplus.body.skeleton import SKELETON
from pacerplus.core.rotations import to_matrix
from pacerplus.lifter.config import LifterConfig
from pacerplus.lifter.geometry import model_from_optical, normalise

J = SKELETON.num_joints
PARENTS = SKELETON.parents
LOG_DT_FRAMES = 3  # 30 Hz motion frames per 10 Hz log frame
HEAD = SKELETON.index("Head")
ANKLES = SKELETON.indices(["L_Ankle", "R_Ankle"])
TOES = SKELETON.indices(["L_Toe", "R_Toe"])
_NAMES = SKELETON.names
# Each bone's length factor is shared by its left and right joints (index of the left twin or itself).
BONE_TWIN = np.array([_NAMES.index("L_" + n[2:]) if n.startswith("R_") else i for i, n in enumerate(_NAMES)])
LIMBS = np.array([i for i, n in enumerate(_NAMES) if n.split("_")[-1] in ("Knee", "Ankle", "Toe", "Elbow", "Wrist", "Hand", "Shoulder")])
HIDDEN_PARTS = {
    "legs": [SKELETON.index(n) for n in ("L_Knee", "L_Ankle", "L_Toe", "R_Knee", "R_Ankle", "R_Toe")],
    "lower": [int(j) for j in SKELETON.parts["lower"]],
    "left_arm": [int(j) for j in SKELETON.parts["left_arm"]],
    "right_arm": [int(j) for j in SKELETON.parts["right_arm"]],
    "head": [SKELETON.index("Neck"), SKELETON.index("Head")],
}


@dataclass(frozen=True)
class MotionBank:
    """Motions at 30 Hz, clips back to back."""

    root: np.ndarray  # [N, 3] float32 root positions (m)
    rot: np.ndarray  # [N, 24, 3, 3] float32 joint world rotations
    starts: np.ndarray  # [C] first row of each clip
    lengths: np.ndarray  # [C] rows of each clip

    def save(self, path) -> None:
        np.savez(path, root=self.root, rot=self.rot, starts=self.starts, lengths=self.lengths)

    @classmethod
    def load(cls, path) -> "MotionBank":
        with np.load(path) as z:
            return cls(z["root"], z["rot"], z["starts"], z["lengths"])


def build_bank(corpus: dict, seed: int, count: int) -> MotionBank:
    """Items 0..count-1 of the policy corpus (`collect.corpus` section, `seed`) as a MotionBank."""
    from pacerplus.policy.corpus import build_reference, sample_item

    roots, rots, lengths = [], [], []
    for i in range(count):
        clip = build_reference(sample_item(corpus, seed, i)).clip
        _, quat = clip.fk()
        roots.append(clip.root_pos.astype(np.float32))
        rots.append(to_matrix(quat).astype(np.float32))
        lengths.append(clip.num_frames)
    lengths_a = np.array(lengths, int)
    starts = np.concatenate([[0], np.cumsum(lengths_a)[:-1]]).astype(int)
    return MotionBank(np.concatenate(roots), np.concatenate(rots), starts, lengths_a)


@dataclass(frozen=True)
class Batch:
    x: np.ndarray  # [B, W, 24, 3] float32 network input
    pos: np.ndarray  # [B, 24, 3] float32 centre frame root-relative joint positions, model frame (m)
    rot: np.ndarray  # [B, 24, 3, 3] float32: [:, 0] pelvis in the model frame, [:, j] parent-relative
    uv: np.ndarray  # [B, W, 24, 2] keypoint pixels (NaN unseen)
    conf: np.ndarray  # [B, W, 24]
    box: np.ndarray  # [B, W, 4] px (NaN unseen)
    intrinsic: np.ndarray  # [B, 4] f_u, f_v, c_u, c_v


def _u(rng: np.random.Generator, lo_hi, size=None) -> np.ndarray:
    return rng.uniform(float(lo_hi[0]), float(lo_hi[1]), size)


def _camera_axes(yaw: np.ndarray, pitch: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """[B, 3, 3] optical -> world rotations (columns: image right, image down, forward) of level
    cameras turned by yaw (about world z), pitched down by `pitch` and rolled by `roll` (rad)."""
    f = np.stack([np.cos(yaw) * np.cos(pitch), np.sin(yaw) * np.cos(pitch), -np.sin(pitch)], -1)
    r = np.cross(f, np.array([0.0, 0.0, 1.0]))
    r /= np.linalg.norm(r, axis=-1, keepdims=True)
    d = np.cross(f, r)
    cr, sr = np.cos(roll)[:, None], np.sin(roll)[:, None]
    r, d = cr * r + sr * d, -sr * r + cr * d
    return np.stack([r, d, f], -1)


def sample_windows(bank: MotionBank, cfg: LifterConfig, rng: np.random.Generator, batch: int,
                   occlusion: bool = True) -> Batch:
    """One batch of `batch` windows (`occlusion` False: no dropped, hidden, far-side or outlier keypoints)."""
    W, h, B = cfg.window, cfg.window // 2, batch
    cam, kc, mc = cfg.camera, cfg.keypoints, cfg.motions
    # Motion: clip (by length), centre frame, the 10 Hz frames around it.
    clip = rng.choice(len(bank.lengths), B, p=bank.lengths / bank.lengths.sum())
    centre = (rng.uniform(size=B) * bank.lengths[clip]).astype(int)
    offs = centre[:, None] + LOG_DT_FRAMES * (np.arange(W) - h)[None]
    inside = (offs >= 0) & (offs < bank.lengths[clip][:, None])
    rows = bank.starts[clip][:, None] + np.clip(offs, 0, bank.lengths[clip][:, None] - 1)
    Rw = bank.rot[rows].astype(np.float64)  # [B, W, 24, 3, 3]
    root = bank.root[rows].astype(np.float64)  # [B, W, 3]
    # Body: scaled skeleton (FK from the stored world rotations).
    factor = _u(rng, mc.body_scale, (B, 1)) * (1.0 + _u(rng, (-mc.bone_jitter, mc.bone_jitter), (B, J)))[:, BONE_TWIN]
    offsets = SKELETON.offsets[None] * factor[..., None]  # [B, 24, 3]
    pos = np.empty((B, W, J, 3))
    pos[:, :, 0] = root
    for j in range(1, J):
        p = PARENTS[j]
        pos[:, :, j] = pos[:, :, p] + (Rw[:, :, p] @ offsets[:, None, j, :, None])[..., 0]
    marker = rng.standard_normal((B, J, 3)) * mc.marker_jitter
    seen_pts = pos + (Rw @ marker[:, None, :, :, None])[..., 0]
    scale = factor[:, :1]  # [B, 1]
    head_top = pos[:, :, HEAD] + Rw[:, :, HEAD, :, 2] * (0.12 * scale[:, None])
    soles = pos[:, :, ANKLES].copy()
    soles[..., 2] -= 0.08 * scale[:, None]
    extent_pts = np.concatenate([pos, head_top[:, :, None], soles, pos[:, :, TOES]], 2)

    # Intrinsics.
    width = rng.integers(int(cam.width[0]), int(cam.width[1]) + 1, B).astype(float)
    height = np.round(width * _u(rng, cam.aspect, B))
    f_u = width / 2 / np.tan(np.radians(_u(rng, cam.hfov, B)) / 2)
    f_v = f_u * (1.0 + 0.01 * rng.standard_normal(B))
    c_u = width / 2 + cam.principal_jitter * width * rng.standard_normal(B)
    c_v = height / 2 + cam.principal_jitter * height * rng.standard_normal(B)
    intr = np.stack([f_u, f_v, c_u, c_v], -1)
    # Camera: around the centre frame's pelvis, far enough that the person is >= min_box_height.
    pelvis = pos[:, h, 0]
    ground = extent_pts[:, h, :, 2].min(-1)
    d_max = np.maximum(f_v * 1.6 * scale[:, 0] / max(cam.min_box_height, 1.0) * 0.9, cam.distance[0])
    dist = np.minimum(np.exp(_u(rng, np.log(cam.distance), B)), d_max)
    az = rng.uniform(-np.pi, np.pi, B)
    C = pelvis + dist[:, None] * np.stack([np.cos(az), np.sin(az), np.zeros(B)], -1)
    C[:, 2] = ground + _u(rng, cam.height, B)
    to_p = pelvis - C
    x_img = rng.uniform(-1.0, 1.0, B) * cam.across * (width / 2) / f_u  # where the person lands across the image
    yaw = np.arctan2(to_p[:, 1], to_p[:, 0]) + np.arctan(x_img)
    elev = np.arctan2(-to_p[:, 2], np.hypot(to_p[:, 0], to_p[:, 1]))  # pelvis below the camera: positive
    half_v = np.arctan(height / 2 / f_v)
    pitch = np.clip(np.radians(_u(rng, cam.pitch, B)), elev - 0.8 * half_v, elev + 0.8 * half_v)
    roll = np.radians(rng.uniform(-cam.roll, cam.roll, B))
    R_wc = _camera_axes(yaw, pitch, roll)
    vel = _u(rng, cam.speed, B)[:, None] * np.stack([np.cos(a := rng.uniform(-np.pi, np.pi, B)), np.sin(a), np.zeros(B)], -1)
    C_t = C[:, None] + vel[:, None] * (0.1 * (np.arange(W) - h))[None, :, None]

    def project(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        X = (points - C_t[:, :, None]) @ R_wc[:, None]  # optical-frame coordinates
        z = X[..., 2]
        zs = np.where(z > 0.1, z, np.nan)
        u = f_u[:, None, None] * X[..., 0] / zs + c_u[:, None, None]
        v = f_v[:, None, None] * X[..., 1] / zs + c_v[:, None, None]
        return np.stack([u, v], -1), X

    uv, X = project(seen_pts)
    ext_uv, _ = project(extent_pts)
    # Box: the joints' extent with head top and soles, scaled and shifted.
    lo, hi = np.nanmin(ext_uv, 2), np.nanmax(ext_uv, 2)  # [B, W, 2]
    centre_uv, size = (lo + hi) / 2, hi - lo
    box_h = size[..., 1] * _u(rng, kc.box_scale, (B, W))
    box_w = np.maximum(size[..., 0], 0.35 * size[..., 1]) * box_h / np.maximum(size[..., 1], 1e-9)
    centre_uv = centre_uv + kc.box_shift * box_h[..., None] * rng.standard_normal((B, W, 2))
    box = np.concatenate([centre_uv - np.stack([box_w, box_h], -1) / 2, centre_uv + np.stack([box_w, box_h], -1) / 2], -1)
    if kc.box_clip:  # label boxes end at the image border
        box = np.stack([np.clip(box[..., 0], 0, width[:, None]), np.clip(box[..., 1], 0, height[:, None]),
                        np.clip(box[..., 2], 0, width[:, None]), np.clip(box[..., 3], 0, height[:, None])], -1)
        box_h = box[..., 3] - box[..., 1]
    seen = inside & np.isfinite(box).all(-1) & (box_h >= cam.min_box_height)
    seen[:, h] = np.isfinite(box[:, h]).all(-1)  # the centre frame is always seen (small boxes too)

    # Keypoint noise and confidences.
    sigma = _u(rng, kc.noise, (B, 1, 1)) * np.ones((B, W, J))
    conf = 1.0 - rng.exponential(1.0, (B, W, J)) * _u(rng, kc.conf_spread, (B, 1, 1))
    if occlusion:
        behind = X[..., 2] - X[:, :, :1, 2] > 0.05 * scale[:, :, None]
        far = np.zeros((B, W, J), bool)
        far[:, :, LIMBS] = behind[:, :, LIMBS]
        conf = np.where(far, conf * _u(rng, kc.far_side, (B, W, J)), conf)
        sigma = np.where(far, 1.5 * sigma, sigma)
        out = rng.uniform(size=(B, W, J)) < kc.outliers
        conf = np.where(out, conf * rng.uniform(0.2, 0.9, (B, W, J)), conf)
        sigma = np.where(out, 0.12, sigma)
    uv = uv + sigma[..., None] * box_h[..., None, None] * rng.standard_normal((B, W, J, 2))
    u_ok = (uv[..., 0] >= 0) & (uv[..., 0] < width[:, None, None]) & (uv[..., 1] >= 0) & (uv[..., 1] < height[:, None, None])
    conf = np.where(u_ok, np.clip(conf, 0.0, 1.0), 0.0)
    if occlusion:
        drop = rng.uniform(size=(B, W, J)) < _u(rng, kc.drop_joint, (B, 1, 1))
        conf = np.where(drop, 0.0, conf)
        frame_drop = rng.uniform(size=(B, W)) < _u(rng, kc.drop_frame, (B, 1))
        frame_drop[:, h] = False
        seen &= ~frame_drop
        parts = list(HIDDEN_PARTS)
        for b in np.flatnonzero(rng.uniform(size=B) < kc.hidden_part):
            joints = HIDDEN_PARTS[parts[int(rng.integers(len(parts)))]]
            n = int(rng.integers(1, W + 1))
            a = int(rng.integers(0, W - n + 1))
            sel = np.ix_(np.arange(a, a + n), joints)
            if rng.uniform() < kc.hidden_guess:
                conf[b][sel] = rng.uniform(0.0, 0.5, (n, len(joints)))
                uv[b][sel] += 0.1 * box_h[b, a:a + n, None, None] * rng.standard_normal((n, len(joints), 2))
            else:
                conf[b][sel] = 0.0
        if kc.bad_frame[1] > 0:  # the keypoint model fails on a frame: every keypoint doubtful and far off
            bad = rng.uniform(size=(B, W)) < _u(rng, kc.bad_frame, (B, 1))
            conf = np.where(bad[..., None], conf * rng.uniform(0.0, 0.3, (B, W, J)), conf)
            uv = uv + np.where(bad[..., None, None], 0.15 * box_h[..., None, None] * rng.standard_normal((B, W, J, 2)), 0.0)
    conf = np.where(seen[..., None], conf, 0.0)
    uv = np.where((seen[..., None] & (conf > 0))[..., None], uv, np.nan)
    box = np.where(seen[..., None], box, np.nan)
    x = normalise(uv, conf, box, intr[:, None])

    # Targets: the centre frame in its box's model frame.
    M = model_from_optical(box[:, h], intr) @ np.swapaxes(R_wc, 1, 2)  # world -> model
    rel = pos[:, h] - pos[:, h, :1]
    t_pos = np.einsum("bak,bjk->bja", M, rel)
    t_rot = np.empty((B, J, 3, 3))
    t_rot[:, 0] = M @ Rw[:, h, 0]
    t_rot[:, 1:] = np.swapaxes(Rw[:, h, PARENTS[1:]], -1, -2) @ Rw[:, h, 1:]
    return Batch(x.astype(np.float32), t_pos.astype(np.float32), t_rot.astype(np.float32), uv, conf, box, intr)
