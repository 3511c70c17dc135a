"""The Q-network (an MLP), the Bellman target of eq. 1 (plain or Double DQN), target sync."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from mjdrive.evaluation import mlp_q_values

__all__ = ["QNetwork", "td_target", "sync_target"]


class QNetwork(nn.Module):
    """MLP ``state -> Q(state, .)`` with ReLU hidden layers.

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
        self._cache_layers()

    def _cache_layers(self) -> None:
        # (weight, bias) of each Linear: indexing an nn.Sequential walks its modules on every
        # forward (measured: docs/notebook/2026-12-17-eq9-epsilon-after-a-traversal.md)
        self._layers = tuple((m.weight, m.bias) for m in self.net if isinstance(m, nn.Linear))
        # numpy views of the same memory (CPU only): in-place weight copies show through
        self._np_layers = (
            tuple((w.detach().numpy(), b.detach().numpy()) for w, b in self._layers)
            if all(w.device.type == "cpu" and w.dtype == torch.float32 for w, _ in self._layers)
            else None
        )

    def _apply(self, fn, recurse=True):  # .to() / .cuda() / .share_memory_() may swap tensors
        out = super()._apply(fn, recurse)
        self._cache_layers()
        return out

    def __getstate__(self):  # copy.deepcopy, pickle: numpy views would come back as copies
        state = dict(self.__dict__)
        state.pop("_np_layers", None)
        return state

    def __setstate__(self, state):
        super().__setstate__(state)
        self._cache_layers()

    def load_state_dict(self, state_dict, strict=True, assign=False):  # assign swaps them too
        out = super().load_state_dict(state_dict, strict=strict, assign=assign)
        self._cache_layers()
        return out

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values, shape ``(batch, n_actions)``."""
        if torch.jit.is_scripting():
            return self.net(obs)
        return self._forward_eager(obs)

    @torch.jit.unused
    def _forward_eager(self, obs: torch.Tensor) -> torch.Tensor:
        """``self.net``'s arithmetic, op for op, on the cached weights instead of a module
        call per Linear and ReLU, which costs a measurable part of each small forward on a CPU
        (docs/notebook/2026-12-17-eq9-epsilon-after-a-traversal.md, "Throughput"); the learner
        does three per update, the actor one per step. TorchScript compiles ``self.net``."""
        x = obs
        for weight, bias in self._layers[:-1]:
            x = torch.relu_(F.linear(x, weight, bias))
        weight, bias = self._layers[-1]
        return F.linear(x, weight, bias)

    def greedy_numpy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a Q(obs, a)`` computed by numpy on views of the CPU weights
        (:func:`mjdrive.evaluation.mlp_q_values`, the forward of the shipped policies).

        For the actor-learner's actor, one small batch per step: right after an env step
        the caches are cold, and numpy is cheaper than torch there (docs/TRAINING.md,
        "Throughput"; batch 1: docs/benchmarks/inference_speed.txt). The Q-values can differ
        from torch's in the last bits (another matrix product), so a near-tie may pick another
        action: the synchronous loop, which must repeat a run exactly, keeps :meth:`forward`.

        Raises:
            RuntimeError: the weights are not float32 on the CPU.
        """
        if self._np_layers is None:
            raise RuntimeError("greedy_numpy needs float32 weights on the CPU; use forward()")
        return mlp_q_values(self._np_layers, np.asarray(obs, dtype=np.float32)).argmax(axis=1)

    @torch.no_grad()
    def act(self, obs: torch.Tensor) -> torch.Tensor:
        """Greedy actions ``argmax_a Q(obs, a)``, shape ``(batch,)``."""
        return self(obs).argmax(dim=1)


@torch.no_grad()
def td_target(
    q_net: nn.Module,
    q_net_target: nn.Module,
    rewards: torch.Tensor,
    next_obs: torch.Tensor,
    dones: torch.Tensor,
    gamma: float,
    double: bool,
) -> torch.Tensor:
    """The Bellman target ``y = r + gamma * (1 - done) * Q_target(s', a*)`` (eq. 1).

    Plain DQN takes ``a* = argmax_a Q_target(s', a)`` (i.e. ``max_a Q_target``); Double DQN
    (van Hasselt et al., 2016) selects ``a* = argmax_a Q_online(s', a)`` and evaluates it with
    the target network.

    Args:
        q_net: online network (only used when ``double``).
        q_net_target: target network.
        rewards: ``(B,)`` rewards.
        next_obs: ``(B, obs_dim)`` next states.
        dones: ``(B,)`` 1.0 where the episode terminated (no bootstrap), else 0.0.
        gamma: discount factor.
        double: Double DQN action selection.

    Returns:
        ``(B,)`` targets (no gradient).
    """
    next_q_target = q_net_target(next_obs)
    if double:
        best = q_net(next_obs).argmax(dim=1, keepdim=True)
        next_v = next_q_target.gather(1, best).squeeze(1)
    else:
        next_v = next_q_target.max(dim=1).values
    return rewards + gamma * (1.0 - dones) * next_v


@torch.no_grad()
def sync_target(q_net: nn.Module, q_net_target: nn.Module, tau: float = 1.0) -> None:
    """Move the target network toward the online one.

    ``tau = 1`` is a hard copy; ``0 < tau < 1`` is Polyak averaging
    ``target <- tau * online + (1 - tau) * target``.
    """
    if tau >= 1.0:
        q_net_target.load_state_dict(q_net.state_dict())
        return
    tgt = list(q_net_target.parameters())
    src = list(q_net.parameters())
    torch._foreach_mul_(tgt, 1.0 - tau)
    torch._foreach_add_(tgt, src, alpha=tau)
    for bt, bs in zip(q_net_target.buffers(), q_net.buffers(), strict=True):
        bt.copy_(bs)
