"""The Q-network: an MLP ``state -> Q(state, .)`` with ReLU hidden layers."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from mjdrive.evaluation import mlp_q_values

__all__ = ["QNetwork"]


class QNetwork(nn.Module):
    """MLP ``state -> Q(state, .)`` with ReLU hidden layers (``nn.Sequential`` of
    ``nn.Linear`` and ``nn.ReLU``; its state dict keys are ``net.<i>.weight`` / ``.bias``).

    Args:
        obs_dim: length of the flat observation (10 for mjdrive).
        n_actions: number of discrete actions (7 for mjdrive).
        hidden: widths of the hidden layers, e.g. ``(256, 256)``.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__()
        self.obs_dim = int(obs_dim)
        self.n_actions = int(n_actions)
        self.hidden = tuple(int(h) for h in hidden)
        layers: list[nn.Module] = []
        width = self.obs_dim
        for h in self.hidden:
            layers += [nn.Linear(width, h), nn.ReLU()]
            width = h
        layers.append(nn.Linear(width, self.n_actions))
        self.net = nn.Sequential(*layers)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values, shape ``(batch, n_actions)``."""
        return self.net(obs)

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Greedy actions ``argmax_a Q(obs, a)``, shape ``(batch,)``."""
        return self(obs).argmax(dim=1)

    def greedy_numpy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a Q(obs, a)`` computed by numpy (:func:`mjdrive.evaluation.mlp_q_values`,
        the forward of the shipped policies) on the float32 CPU weights. The actor-learner's
        actor uses :class:`mjdrive.train.agent.fast_paths.NumpyGreedy`, the same arithmetic
        on views made once.

        Raises:
            RuntimeError: the weights are not float32 on the CPU.
        """
        linears = [m for m in self.net if isinstance(m, nn.Linear)]
        if any(m.weight.device.type != "cpu" or m.weight.dtype != torch.float32 for m in linears):
            raise RuntimeError("greedy_numpy needs float32 weights on the CPU; use forward()")
        layers = [(m.weight.detach().numpy(), m.bias.detach().numpy()) for m in linears]
        return mlp_q_values(layers, np.asarray(obs, dtype=np.float32)).argmax(axis=1)
