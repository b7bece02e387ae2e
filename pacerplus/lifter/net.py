"""The lifter network (torch): a residual MLP over a flattened window of normalised keypoints.

Input [B, W, 24, 3] (x, y, confidence per keypoint and frame; `geometry.normalise`), standardised
by per-feature mean and std buffers (folded into the ONNX graph). Outputs: `positions` [B, 24, 3]
root-relative joint positions in the centre frame's model frame (m) and `rotations` [B, 24, 6]
(6D: the first two columns of each rotation matrix; joint 0 the pelvis in the model frame, the
others parent-relative). The 6D head is offset by the identity so an untrained net starts at the
rest pose.
"""

from __future__ import annotations

import torch
from torch import nn

from pacerplus.body.skeleton import SKELETON

J = SKELETON.num_joints
FORMAT = "pacerplus-lifter-model"


class Block(nn.Module):
    def __init__(self, width: int, dropout: float):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(width, width), nn.LayerNorm(width), nn.ReLU(), nn.Dropout(dropout),
                                 nn.Linear(width, width), nn.LayerNorm(width), nn.ReLU(), nn.Dropout(dropout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.net(x)


class LifterNet(nn.Module):
    def __init__(self, window: int, hidden: int, blocks: int, dropout: float):
        super().__init__()
        self.window = int(window)
        n_in = self.window * J * 3
        self.register_buffer("in_mean", torch.zeros(n_in))
        self.register_buffer("in_std", torch.ones(n_in))
        self.stem = nn.Sequential(nn.Linear(n_in, hidden), nn.LayerNorm(hidden), nn.ReLU(), nn.Dropout(dropout))
        self.blocks = nn.Sequential(*[Block(hidden, dropout) for _ in range(blocks)])
        self.head = nn.Linear(hidden, J * 9)
        nn.init.zeros_(self.head.bias)
        nn.init.normal_(self.head.weight, std=1e-3)
        ident = torch.tensor([1.0, 0.0, 0.0, 0.0, 1.0, 0.0]).repeat(J)
        self.register_buffer("rot_offset", ident)

    def set_input_scale(self, mean: torch.Tensor, std: torch.Tensor) -> None:
        self.in_mean.copy_(mean.reshape(-1))
        self.in_std.copy_(std.reshape(-1))

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = (x.reshape(x.shape[0], -1) - self.in_mean) / self.in_std
        y = self.head(self.blocks(self.stem(z)))
        pos = y[:, : J * 3].reshape(-1, J, 3)
        rot = (y[:, J * 3:] + self.rot_offset).reshape(-1, J, 6)
        return pos, rot


def sixd_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """[..., 3, 3] from 6D [..., 6] (Gram-Schmidt; as geometry.sixd_to_matrix)."""
    a, b = x[..., :3], x[..., 3:]
    c0 = a / a.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    b = b - (c0 * b).sum(-1, keepdim=True) * c0
    c1 = b / b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    c2 = torch.cross(c0, c1, dim=-1)
    return torch.stack([c0, c1, c2], -1)


def fk_matrices(rot: torch.Tensor) -> torch.Tensor:
    """[B, 24, 3] root-relative joint positions of the mean skeleton from rotations [B, 24, 3, 3]
    (joint 0 the root's orientation, the others parent-relative)."""
    offsets = torch.as_tensor(SKELETON.offsets, dtype=rot.dtype)
    glob = [rot[:, 0]]
    pos = [torch.zeros(rot.shape[0], 3, dtype=rot.dtype)]
    for j in range(1, J):
        p = int(SKELETON.parents[j])
        glob.append(glob[p] @ rot[:, j])
        pos.append(pos[p] + glob[p] @ offsets[j])
    return torch.stack(pos, 1)


def build_net(meta: dict) -> LifterNet:
    return LifterNet(int(meta["window"]), int(meta["hidden"]), int(meta["blocks"]), float(meta["dropout"]))
