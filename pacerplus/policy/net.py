"""The policy network in torch (training and export only; the product runs the ONNX file).

`PolicyMLP` takes raw observations: the observation normaliser (mean, std, clip) and the
action scale (the fit standardises the actions it regresses) are buffers of the module, so the
exported graph is the whole map raw observation -> action (PD-target offsets, rad).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

ACTIVATIONS = {"relu": nn.ReLU, "elu": nn.ELU, "tanh": nn.Tanh}


class PolicyMLP(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: Sequence[int] = (512, 512, 512), activation: str = "relu",
                 clip: float = 5.0):
        super().__init__()
        layers: list[nn.Module] = []
        width = obs_dim
        for h in hidden:
            layers += [nn.Linear(width, int(h)), ACTIVATIONS[activation]()]
            width = int(h)
        layers.append(nn.Linear(width, act_dim))
        self.body = nn.Sequential(*layers)
        self.clip = float(clip)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_std", torch.ones(obs_dim))
        self.register_buffer("act_mean", torch.zeros(act_dim))
        self.register_buffer("act_std", torch.ones(act_dim))

    def set_scales(self, obs_mean: np.ndarray, obs_std: np.ndarray, act_mean: np.ndarray, act_std: np.ndarray) -> None:
        for name, value in (("obs_mean", obs_mean), ("obs_std", obs_std), ("act_mean", act_mean), ("act_std", act_std)):
            getattr(self, name).copy_(torch.as_tensor(np.asarray(value), dtype=torch.float32))

    def normalized(self, obs: torch.Tensor) -> torch.Tensor:
        """The standardised action (what the fit's loss compares) of raw observations."""
        x = torch.clamp((obs - self.obs_mean) / self.obs_std, -self.clip, self.clip)
        return self.body(x)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.normalized(obs) * self.act_std + self.act_mean


def build_net(meta: dict) -> PolicyMLP:
    """The module a saved model's metadata describes (weights not loaded)."""
    return PolicyMLP(int(meta["obs_dim"]), int(meta["act_dim"]), [int(h) for h in meta["hidden"]], str(meta["activation"]),
                     float(meta["obs_clip"]))
