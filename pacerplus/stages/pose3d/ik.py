"""Inverse kinematics of the fixed 24-joint skeleton onto 3D joint targets, all frames at once.

Unknowns: local rotations (axis-angle) of every joint at every frame, index 0 the Pelvis world
orientation. Objective (torch, Adam):

* data: confidence-weighted squared distance of the pelvis-relative FK joints to the targets
  (the targets scaled once per clip to the skeleton's limb lengths);
* smoothness: `smoothing` x a robust (Charbonnier) penalty on the joints' second differences in
  time. Small jitter costs quadratically and is smoothed away; a real fast gesture costs only
  linearly in its size, so it is kept rather than blurred;
* a small pull towards the rest rotation (fixes bone twist and joints nothing observes), and soft
  joint limits from the skeleton.
Frames with no targets (weight 0) are filled by the smoothness term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from pacerplus.core.rotations import from_scipy, to_rotvec
from pacerplus.body.skeleton import SKELETON, Skeleton, a_pose_local_quat, fk_torch, rest_local_quat
from pacerplus.stages.pose3d.surface import (capsule_ends, capsules, fk_rotations, geman_mcclure, nearest_capsules,
                                             surface_distance)

# Limbs used to scale targets to the skeleton (parent, child) by name.
_SCALE_LIMBS = (("L_Hip", "L_Knee"), ("L_Knee", "L_Ankle"), ("R_Hip", "R_Knee"), ("R_Knee", "R_Ankle"),
                ("L_Shoulder", "L_Elbow"), ("L_Elbow", "L_Wrist"), ("R_Shoulder", "R_Elbow"), ("R_Elbow", "R_Wrist"),
                ("Pelvis", "Neck"))


# m^2 per m: makes `smoothing` = 1 weigh 2 cm of jitter about like 1 cm of data error.
SMOOTH_SCALE = 0.05
# The LiDAR term measures each return against its NEAREST shapes only, chosen again every
# NEAREST_EVERY iterations (all 24 every iteration cost twice the whole fit).
NEAREST = 4
NEAREST_EVERY = 20


@dataclass(frozen=True)
class Reprojection:
    """2D evidence for the fit: per view (one camera at one frame) the camera, the 2D joints and the
    person's world anchor at that frame. `row` None: one view per frame (V = F), in frame order."""

    anchor: np.ndarray  # [F, 3] world position the pelvis is placed at (box centre), NaN = no camera
    camera_from_world: np.ndarray  # [V, 4, 4] Waymo camera frame <- world
    intrinsic: np.ndarray  # [V, 4] f_u, f_v, c_u, c_v
    uv: np.ndarray  # [V, 24, 2] detected joints (px)
    weights: np.ndarray  # [V, 24] their confidences (0 = unused)
    height_px: np.ndarray  # [V] person box height (px): 2D errors are measured in box heights
    person_height: float = 1.7  # m: turns box heights back into metres, like the 3D term
    row: np.ndarray | None = None  # [V] the frame of each view

    def rows(self) -> np.ndarray:
        return np.arange(len(self.intrinsic)) if self.row is None else np.asarray(self.row, int)


@dataclass(frozen=True)
class LidarEvidence:
    """LiDAR returns on the pedestrian, pulled onto the posed body's surface (surface.py)."""

    anchor: np.ndarray  # [F, 3] world position the pelvis is placed at (box centre), every frame
    row: np.ndarray  # [P] the frame of each return
    xyz: np.ndarray  # [P, 3] world position (m)


@dataclass(frozen=True)
class BoxEvidence:
    """The labelled 3D box per frame: the posed body's tight heading-aligned box is pulled onto it."""

    centre: np.ndarray  # [F, 3] world (NaN = no box)
    size: np.ndarray  # [F, 3] length (along heading), width, height
    heading: np.ndarray  # [F] yaw (rad)


@dataclass(frozen=True)
class FittedPose:
    """What `fit_pose` gives."""

    local_quat: np.ndarray  # [F, 24, 4] wxyz
    offset: np.ndarray  # [F, 3] fitted pelvis offset from the anchor (0 without 2D or LiDAR evidence)
    joints: np.ndarray  # [F, 24, 3] pelvis-relative FK joints of the (scaled) skeleton


@dataclass(frozen=True)
class IKConfig:
    smoothing: float = 1.0  # weight of the robust smoothness term
    smooth_eps: float = 0.02  # m: below this second difference the penalty is quadratic
    prior: float = 1e-4  # pull of every rotation towards rest (per joint, vs the data term in m^2)
    limits: float = 1.0  # weight of the soft joint-limit penalty
    iterations: int = 300
    learning_rate: float = 0.05
    min_weight: float = 0.05  # confidences below this are ignored in the data term
    reprojection: float = 1.0  # weight of the 2D reprojection term (when 2D evidence is given)
    anchor_prior: float = 0.1  # pull of the per-frame pelvis offset from its anchor (per m^2)
    lidar: float = 0.0  # weight of the LiDAR surface term (when LiDAR evidence is given; 0 = off)
    lidar_scale: float = 0.04  # m: Geman-McClure scale of the point-to-surface distance
    foot_prior: float = 0.0  # pull of the ankle and toe rotations towards rest (a flat foot), per rad^2
    box: float = 0.0  # weight of the term pulling the posed body's tight box onto the labelled 3D box


def target_scale(targets: np.ndarray, weights: np.ndarray, skeleton: Skeleton = SKELETON) -> float:
    """Skeleton limb length / target limb length (weighted median over frames and limbs)."""
    rest = skeleton.rest_positions()
    ratios, w = [], []
    for a, b in _SCALE_LIMBS:
        ia, ib = SKELETON.index(a), SKELETON.index(b)
        length = np.linalg.norm(targets[:, ib] - targets[:, ia], axis=-1)
        ok = (length > 1e-3) & np.isfinite(length)
        ratios.append(np.linalg.norm(rest[ib] - rest[ia]) / np.where(ok, length, 1.0))
        w.append(np.where(ok, np.minimum(weights[:, ia], weights[:, ib]), 0.0))
    r, ww = np.concatenate(ratios), np.concatenate(w)
    if ww.sum() <= 0:
        return 1.0
    order = np.argsort(r)
    cum = np.cumsum(ww[order])
    return float(r[order][np.searchsorted(cum, 0.5 * cum[-1])])


def initial_root(targets: np.ndarray) -> np.ndarray:
    """[F, 3] Pelvis axis-angle from each frame's hips (left axis) and spine (up axis)."""
    left = targets[:, SKELETON.index("L_Hip")] - targets[:, SKELETON.index("R_Hip")]
    up = targets[:, SKELETON.index("Neck")] - targets[:, SKELETON.index("Pelvis")]
    out = np.zeros((len(targets), 3))
    for t in range(len(targets)):
        if np.isfinite(left[t]).all() and np.isfinite(up[t]).all() and np.linalg.norm(left[t]) > 1e-6:
            rot, _ = Rotation.align_vectors(np.stack([up[t], left[t]]), np.array([[0, 0, 1.0], [0, 1.0, 0]]),
                                            weights=[10.0, 1.0])
            out[t] = rot.as_rotvec()
    return out


def _limit_bounds() -> tuple[np.ndarray, np.ndarray]:
    lo = np.full((SKELETON.num_joints, 3), -np.pi)
    hi = np.full((SKELETON.num_joints, 3), np.pi)
    for j in range(1, SKELETON.num_joints):
        lim = np.deg2rad(np.array(SKELETON.limits_deg(j)))
        lo[j], hi[j] = lim[:, 0], lim[:, 1]
    return lo, hi


def fit_rotations(targets: np.ndarray, weights: np.ndarray, cfg: IKConfig = IKConfig(), seed: int = 0,
                  init_quat: np.ndarray | None = None, reproj: Reprojection | None = None,
                  lidar: LidarEvidence | None = None, skeleton: Skeleton = SKELETON) -> np.ndarray:
    """Local rotations [F, 24, 4] (wxyz) of `fit_pose`."""
    return fit_pose(targets, weights, cfg, seed, init_quat, reproj, lidar, skeleton).local_quat


def fit_pose(targets: np.ndarray, weights: np.ndarray, cfg: IKConfig = IKConfig(), seed: int = 0,
             init_quat: np.ndarray | None = None, reproj: Reprojection | None = None,
             lidar: LidarEvidence | None = None, skeleton: Skeleton = SKELETON,
             root_yaw: np.ndarray | None = None, box: BoxEvidence | None = None) -> FittedPose:
    """Local rotations [F, 24, 4] (wxyz) whose pelvis-relative FK best matches targets [F, 24, 3].

    `init_quat` [F, 24, 4] (e.g. an HMR model's pose) starts the fit; NaN rows fall back to the
    default start (A-pose, pelvis from the hips and spine, or turned to `root_yaw` [F] where a frame
    has no 3D target). With `reproj`, the joints placed at each frame's anchor (plus a small fitted
    offset) are also projected into each view's camera and pulled towards its detected 2D joints:
    the (more accurate) 2D keypoints correct the 3D guess across each view, and two views fix the
    depth too. With `lidar`, the returns on the pedestrian are pulled onto the surface of the posed
    body's capsules at the same place (robust: a return far from the body costs at most
    `lidar_scale`^2), which fixes the body's place and the limbs the returns fall on, also in frames
    no camera sees. With `box` (and `cfg.box` > 0), the tight heading-aligned box around the posed
    shapes is pulled onto the labelled box (centre and size): it places the body where the returns
    are few or missing. `skeleton` (e.g. surface.scaled_skeleton) gives the
    bone lengths and shapes."""
    import torch
    from kornia.geometry.conversions import axis_angle_to_quaternion

    torch.manual_seed(seed)
    F, J = targets.shape[:2]
    w = np.where(np.isfinite(targets).all(-1) & (weights >= cfg.min_weight), weights, 0.0)
    tgt = np.nan_to_num(targets - targets[:, :1])  # pelvis-relative
    tgt = tgt * target_scale(tgt, w, skeleton)
    init = np.broadcast_to(to_rotvec(a_pose_local_quat(skeleton=skeleton)), (F, J, 3)).copy()
    init[:, 0] = initial_root(np.where(w[..., None] > 0, tgt, np.nan))
    if root_yaw is not None:
        blind = ~(w > 0).any(-1) & np.isfinite(root_yaw)
        init[blind, 0] = np.stack([np.zeros(blind.sum()), np.zeros(blind.sum()), np.asarray(root_yaw)[blind]], -1)
    if init_quat is not None:
        given = np.isfinite(init_quat).all(axis=(1, 2))
        init[given] = to_rotvec(init_quat[given])
    dt = torch.float64
    rv = torch.tensor(init, dtype=dt, requires_grad=True)
    target_t = torch.tensor(tgt, dtype=dt)
    w_t = torch.tensor(w, dtype=dt)
    w_sum = w_t.sum().clamp_min(1e-6)
    offsets = torch.tensor(skeleton.offsets, dtype=dt)
    lo, hi = (torch.tensor(b, dtype=dt) for b in _limit_bounds())
    eps = cfg.smooth_eps
    params = [rv]
    use_2d = reproj is not None and cfg.reprojection > 0 and len(reproj.intrinsic) > 0
    use_lidar = lidar is not None and cfg.lidar > 0 and len(lidar.xyz) > 0
    use_box = box is not None and cfg.box > 0 and use_lidar
    anchor_np = lidar.anchor if use_lidar else (reproj.anchor if use_2d else np.zeros((F, 3)))
    anchor = torch.tensor(np.nan_to_num(anchor_np), dtype=dt)
    offset = torch.zeros((F, 3), dtype=dt, requires_grad=use_2d or use_lidar)
    if use_2d or use_lidar:
        params.append(offset)
    if use_2d:
        vrow = reproj.rows()
        ok = (np.isfinite(reproj.anchor[vrow]).all(-1) & np.isfinite(reproj.height_px) & (reproj.height_px > 0)
              & np.isfinite(reproj.intrinsic).all(-1))
        w2 = np.where(ok[:, None] & np.isfinite(reproj.uv).all(-1) & (reproj.weights >= cfg.min_weight), reproj.weights, 0.0)
        w2_t = torch.tensor(w2, dtype=dt)
        w2_sum = w2_t.sum().clamp_min(1e-6)
        vrow_t = torch.tensor(vrow, dtype=torch.long)
        cfw = torch.tensor(np.nan_to_num(reproj.camera_from_world), dtype=dt)
        intr = torch.tensor(np.nan_to_num(reproj.intrinsic, nan=1.0), dtype=dt)
        uv_t = torch.tensor(np.nan_to_num(reproj.uv), dtype=dt)
        px_to_m = torch.tensor(reproj.person_height / np.where(ok, reproj.height_px, 1.0), dtype=dt)
    if use_lidar:
        caps = capsules(skeleton)
        prow = torch.tensor(np.asarray(lidar.row, int), dtype=torch.long)
        pts = torch.tensor(np.asarray(lidar.xyz, float), dtype=dt)
    if use_box:
        has_box = np.isfinite(box.centre).all(-1) & np.isfinite(box.size).all(-1) & np.isfinite(box.heading)
        yaw = np.where(has_box, box.heading, 0.0)
        axes_np = np.stack([np.stack([np.cos(yaw), np.sin(yaw), 0 * yaw], -1),
                            np.stack([-np.sin(yaw), np.cos(yaw), 0 * yaw], -1),
                            np.tile([0.0, 0.0, 1.0], (F, 1))], 1)  # [F, 3 axes, 3]
        axes = torch.tensor(axes_np, dtype=dt)
        box_c = torch.tensor(np.einsum("fab,fb->fa", axes_np, np.nan_to_num(box.centre)), dtype=dt)
        box_s = torch.tensor(np.nan_to_num(box.size), dtype=dt)
        box_w = torch.tensor(has_box.astype(float), dtype=dt)
        radius = torch.tensor(caps.r, dtype=dt)
    zeros = torch.zeros((F, 3), dtype=dt)

    def fk() -> tuple["torch.Tensor", "torch.Tensor | None"]:
        if use_lidar:  # world rotation matrices for the shapes
            return fk_rotations(rv, offsets, skeleton.parents)
        return fk_torch(zeros, axis_angle_to_quaternion(rv), skeleton)[0], None

    feet = [skeleton.index(n) for n in ("L_Ankle", "L_Toe", "R_Ankle", "R_Toe")]
    opt = torch.optim.Adam(params, lr=cfg.learning_rate)
    for it in range(cfg.iterations):
        opt.zero_grad()
        pos, rot = fk()
        data = (w_t * ((pos - target_t) ** 2).sum(-1)).sum() / w_sum
        loss = data + cfg.prior * (rv[:, 1:] ** 2).sum(-1).mean()
        if cfg.foot_prior > 0:
            loss = loss + cfg.foot_prior * (rv[:, feet] ** 2).sum(-1).mean()
        if use_2d:
            world = pos[vrow_t] + (anchor + offset)[vrow_t][:, None]
            cam = torch.einsum("fab,fjb->fja", cfw[:, :3, :3], world) + cfw[:, None, :3, 3]
            depth = cam[..., 0].clamp_min(0.1)
            u = intr[:, None, 2] - intr[:, None, 0] * cam[..., 1] / depth
            v = intr[:, None, 3] - intr[:, None, 1] * cam[..., 2] / depth
            err2 = ((u - uv_t[..., 0]) ** 2 + (v - uv_t[..., 1]) ** 2) * px_to_m[:, None] ** 2
            loss = loss + cfg.reprojection * (w2_t * err2).sum() / w2_sum
        if use_2d or use_lidar:
            loss = loss + cfg.anchor_prior * (offset ** 2).sum(-1).mean()
        if use_lidar:
            local = pts - (anchor + offset)[prow]
            wa, wb = capsule_ends(pos, rot, caps)
            if it % NEAREST_EVERY == 0:  # each return's nearest few shapes, chosen again now and then
                with torch.no_grad():
                    near = nearest_capsules(local, wa[prow], wb[prow], caps, NEAREST)
            d, _ = surface_distance(local, wa[prow[:, None], near], wb[prow[:, None], near], caps, near)
            loss = loss + cfg.lidar * geman_mcclure(d, cfg.lidar_scale).mean()
        if use_box:
            place = (anchor + offset)[:, None]
            ea = torch.einsum("fkc,fjc->fjk", axes, wa + place)  # [F, J, 3 axes]
            eb = torch.einsum("fkc,fjc->fjk", axes, wb + place)
            low = (torch.minimum(ea, eb) - radius[None, :, None]).min(1).values
            high = (torch.maximum(ea, eb) + radius[None, :, None]).max(1).values
            miss = (((low + high) / 2 - box_c) ** 2).sum(-1) + ((high - low - box_s) ** 2).sum(-1)
            loss = loss + cfg.box * (box_w * miss).sum() / box_w.sum().clamp_min(1.0)
        if F >= 3 and cfg.smoothing > 0:
            acc = pos[2:] - 2 * pos[1:-1] + pos[:-2]
            robust = torch.sqrt((acc ** 2).sum(-1) + eps ** 2) - eps
            loss = loss + cfg.smoothing * SMOOTH_SCALE * robust.mean()
        if cfg.limits > 0:
            over = torch.relu(rv[:, 1:] - hi[1:]) + torch.relu(lo[1:] - rv[:, 1:])
            loss = loss + cfg.limits * (over ** 2).sum() / F
        loss.backward()
        opt.step()
    rvn = rv.detach().numpy()
    with torch.no_grad():
        pos, _ = fk()
    return FittedPose(from_scipy(Rotation.from_rotvec(rvn.reshape(-1, 3)), (F, J)), offset.detach().numpy().copy(),
                      pos.numpy())


__all__ = ["BoxEvidence", "FittedPose", "IKConfig", "LidarEvidence", "Reprojection", "fit_pose", "fit_rotations", "initial_root",
           "rest_local_quat", "target_scale"]
