"""The posed body's surface for the LiDAR term: each joint's collision shape as a capsule, the
distance of points to the nearest one, and the skeleton scaled to a pedestrian's height.

Shapes come from the skeleton yaml (`pacerplus/body/smpl24_skeleton.yaml`, the simulated
humanoid's): a capsule is itself, a sphere a capsule of length 0, a box (the feet) the capsule
along its longest axis with the geometric mean of the two other half-sizes as radius.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pacerplus.body.skeleton import SKELETON, Skeleton, a_pose_local_quat, fk_numpy, standing_root_height


@dataclass(frozen=True)
class Capsules:
    """One capsule per joint, in that joint's frame."""

    a: np.ndarray  # [J, 3] segment start
    b: np.ndarray  # [J, 3] segment end
    r: np.ndarray  # [J] radius (m)


def capsules(skeleton: Skeleton = SKELETON) -> Capsules:
    """The skeleton's collision shapes as capsules (module docstring)."""
    a, b, r = [], [], []
    for geom in skeleton.geoms:
        if "capsule" in geom:
            c = np.asarray(geom["capsule"], float)
            a.append(c[:3]), b.append(c[3:]), r.append(float(geom["r"]))
        elif "sphere" in geom:
            a.append(np.zeros(3)), b.append(np.zeros(3)), r.append(float(geom["sphere"]))
        else:
            pos, half = np.asarray(geom["box"]["pos"], float), np.asarray(geom["box"]["size"], float)
            k = int(np.argmax(half))
            rest = np.delete(half, k)
            rad = float(np.sqrt(rest.prod()))
            axis = np.eye(3)[k] * max(half[k] - rad, 0.0)
            a.append(pos - axis), b.append(pos + axis), r.append(rad)
    return Capsules(np.array(a), np.array(b), np.array(r))


def scaled_skeleton(scale: float, skeleton: Skeleton = SKELETON) -> Skeleton:
    """The skeleton with every offset and shape scaled by `scale` (a uniformly bigger or smaller body)."""
    if scale == 1.0:
        return skeleton

    def geom(g: dict) -> dict:
        if "capsule" in g:
            return {**g, "capsule": [scale * v for v in g["capsule"]], "r": scale * g["r"]}
        if "sphere" in g:
            return {**g, "sphere": scale * g["sphere"]}
        return {**g, "box": {"pos": [scale * v for v in g["box"]["pos"]], "size": [scale * v for v in g["box"]["size"]]}}

    return replace(skeleton, offsets=skeleton.offsets * scale, geoms=tuple(geom(g) for g in skeleton.geoms))


def stature(skeleton: Skeleton = SKELETON) -> float:
    """Sole-to-top-of-head height (m) of the skeleton standing in the A-pose."""
    lq = a_pose_local_quat(skeleton=skeleton)
    pos, _ = fk_numpy(np.array([[0.0, 0.0, standing_root_height(lq, skeleton)]]), lq[None], skeleton)
    head = skeleton.index("Head")
    return float(pos[0, head, 2] + skeleton.geoms[head].get("sphere", 0.0))


def body_scale_from_boxes(box_height: np.ndarray, lo: float = 0.85, hi: float = 1.2, q: float = 90.0) -> float:
    """Scale of the skeleton giving a pedestrian of the `q`-th percentile of its 3D box heights [F]
    (a walking person's box is 1-3 % shorter than standing; the percentile takes the upright frames
    and leaves out a few with an arm up), clipped to [lo, hi]; 1 without a finite height."""
    h = np.asarray(box_height, float)
    h = h[np.isfinite(h) & (h > 0.5)]
    if len(h) == 0:
        return 1.0
    return float(np.clip(np.percentile(h, q) / stature(), lo, hi))


def fk_rotations(rv: "torch.Tensor", offsets: "torch.Tensor", parents: np.ndarray) -> tuple["torch.Tensor", "torch.Tensor"]:
    """Pelvis-relative FK from axis-angles rv [F, J, 3]: positions [F, J, 3] and world rotation
    matrices [F, J, 3, 3] (torch, differentiable)."""
    import torch
    from kornia.geometry.conversions import axis_angle_to_rotation_matrix

    F, J = rv.shape[:2]
    local = axis_angle_to_rotation_matrix(rv.reshape(-1, 3)).reshape(F, J, 3, 3)
    rots, poss = [], []
    for j in range(J):
        p = int(parents[j])
        if p < 0:
            rots.append(local[:, j])
            poss.append(torch.zeros((F, 3), dtype=rv.dtype))
        else:
            rots.append(rots[p] @ local[:, j])
            poss.append(poss[p] + (rots[p] @ offsets[j]))
    return torch.stack(poss, 1), torch.stack(rots, 1)


def capsule_ends(pos: "torch.Tensor", rot: "torch.Tensor", caps: Capsules) -> tuple["torch.Tensor", "torch.Tensor"]:
    """World ends [F, J, 3] x 2 of every capsule from joint positions [F, J, 3] and rotations [F, J, 3, 3]."""
    import torch

    a = torch.as_tensor(caps.a, dtype=pos.dtype)
    b = torch.as_tensor(caps.b, dtype=pos.dtype)
    return pos + torch.einsum("fjab,jb->fja", rot, a), pos + torch.einsum("fjab,jb->fja", rot, b)


def surface_distance(points: "torch.Tensor", wa: "torch.Tensor", wb: "torch.Tensor", caps: Capsules,
                     which: "torch.Tensor | None" = None) -> tuple["torch.Tensor", "torch.Tensor"]:
    """Signed distance [P] of each point [P, 3] to the nearest capsule surface (negative inside) and
    that capsule's joint [P]; `wa`, `wb` [P, K, 3]: the capsules' ends in each point's frame
    (`capsule_ends`, indexed by the points' frames), every capsule (K = J) or the capsules `which`
    [P, K] of each point (`nearest_capsules`)."""
    import torch

    r = torch.as_tensor(caps.r, dtype=points.dtype)
    r = r[which] if which is not None else r
    seg = wb - wa
    rel = points[:, None] - wa
    t = ((rel * seg).sum(-1) / (seg * seg).sum(-1).clamp_min(1e-12)).clamp(0.0, 1.0)
    d = torch.linalg.norm(rel - t[..., None] * seg, dim=-1) - r
    best, k = d.min(dim=1)
    return best, (k if which is None else which.gather(1, k[:, None])[:, 0])


def nearest_capsules(points: "torch.Tensor", wa: "torch.Tensor", wb: "torch.Tensor", caps: Capsules, k: int
                     ) -> "torch.Tensor":
    """[P, k] the `k` capsules nearest each point (ends [P, J, 3] as in `surface_distance`)."""
    import torch

    r = torch.as_tensor(caps.r, dtype=points.dtype)
    seg = wb - wa
    rel = points[:, None] - wa
    t = ((rel * seg).sum(-1) / (seg * seg).sum(-1).clamp_min(1e-12)).clamp(0.0, 1.0)
    d = torch.linalg.norm(rel - t[..., None] * seg, dim=-1) - r
    return torch.topk(d, min(k, d.shape[1]), dim=1, largest=False).indices


def geman_mcclure(d: "torch.Tensor", scale: float) -> "torch.Tensor":
    """scale^2 d^2 / (d^2 + scale^2): like d^2 (m^2) for small residuals, at most scale^2 for outliers."""
    d2 = d * d
    return scale * scale * d2 / (d2 + scale * scale)
