"""The trainer's policies: :class:`GreedyPolicy` (torch) and :func:`load_policy` of a checkpoint.

:func:`pretrained_q_network` is a shipped policy as a torch network (``load_policy``'s
``"pretrained:NAME"``; :mod:`mjdrive.train.policies.ship` writes the shipped files and imports this
module, never the reverse).

The torch-free evaluation (``make_env``, ``evaluate_policy``, ``evaluate_batch``,
``summarize``, the :class:`~mjdrive.evaluation.Policy` protocols) lives in the core module
:mod:`mjdrive.evaluation` and is re-exported here unchanged. :func:`load_policy` is also the
checkpoint loader that the core's :func:`mjdrive.evaluation.load_policy` finds through the
entry point ``mjdrive.policy_loaders:checkpoint``.

The ``mjdrive-eval`` CLI is :mod:`mjdrive.train.policies.eval_command`.
"""

from __future__ import annotations

import os
from typing import TYPE_CHECKING

import numpy as np

from mjdrive.evaluation import (
    PRETRAINED_PREFIX,
    Policy,
    QPolicy,
    evaluate_batch,
    evaluate_policy,
    make_env,
    summarize,
)

if TYPE_CHECKING:  # torch is imported where it is used: `mjdrive-eval --pretrained` needs none
    import torch
    from mjdrive.train.agent.q_network import QNetwork

__all__ = [
    "make_env",
    "resolve_device",
    "GreedyPolicy",
    "load_policy",
    "pretrained_q_network",
    "evaluate_policy",
    "evaluate_batch",
    "summarize",
    "PRETRAINED_PREFIX",
    "Policy",
    "QPolicy",
]


def resolve_device(device: str = "auto") -> torch.device:
    """``'auto'`` -> cuda if available else cpu; otherwise ``torch.device(device)``.

    Raises:
        ValueError: a CUDA device was asked for but torch sees no GPU.
    """
    import torch

    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device={device!r} but torch.cuda.is_available() is False; "
            "use --device cpu (or auto), or install a CUDA build of torch"
        )
    return dev


class GreedyPolicy(QPolicy):
    """``obs -> argmax_a Q(obs, a)`` around a :class:`QNetwork` (a
    :class:`~mjdrive.evaluation.QPolicy`).

    Calling it with one observation returns an ``int``; :meth:`act_batch` takes ``(n, obs_dim)``.
    """

    def __init__(
        self, q_net: QNetwork, device: torch.device | str = "cpu", meta: dict | None = None
    ) -> None:
        import torch

        self.device = torch.device(device)
        self.q_net = q_net.to(self.device).eval()
        self.meta = meta or {}

    def _q(self, obs: np.ndarray) -> torch.Tensor:
        import torch

        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        with torch.inference_mode():
            return self.q_net(x.reshape(-1, self.q_net.obs_dim))

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return self._q(obs).argmax(dim=1).cpu().numpy()

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(obs, a) for every action of one observation, as float64 (traces)."""
        return self._q(obs)[0].double().cpu().numpy()

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.act_batch(obs)[0])


def load_policy(checkpoint_path: str | os.PathLike, device: str = "cpu") -> GreedyPolicy:
    """Load the greedy policy of a ``checkpoint.pt`` / ``best.pt`` (or a run folder's best.pt).

    Args:
        checkpoint_path: a ``.pt`` file, a run folder (``best.pt`` then ``checkpoint.pt``), or
            ``"pretrained:NAME"`` for a policy shipped in :mod:`mjdrive.pretrained` (as torch).
        device: torch device string (``"auto"`` allowed).

    Returns:
        A :class:`GreedyPolicy`; ``.meta`` holds the checkpoint's config and counters (for a
        pretrained policy: its config and ``card``) and ``weights``, the entry loaded: the
        ``--policy-ema`` average ``q_net_policy`` of a checkpoint.pt that has one (what the
        run evaluated), else ``q_net``.

    Raises:
        CheckpointError: missing, corrupt or incompatible file (message names the file).
        ValueError: an unknown pretrained name (the message lists the shipped ones).
    """
    from mjdrive.train.agent.q_network import QNetwork
    from mjdrive.train.runs.checkpoint import load_checkpoint

    path = str(checkpoint_path)
    if path.startswith(PRETRAINED_PREFIX):
        q_net, meta = pretrained_q_network(path[len(PRETRAINED_PREFIX) :])
        return GreedyPolicy(q_net, resolve_device(device), meta)
    if os.path.isdir(path):
        for name in ("best.pt", "checkpoint.pt"):
            if os.path.isfile(os.path.join(path, name)):
                path = os.path.join(path, name)
                break
    ckpt = load_checkpoint(path)
    q_net = QNetwork(int(ckpt["obs_dim"]), int(ckpt["n_actions"]), ckpt["hidden"])
    # a --policy-ema run evaluates, keeps and ships the average, not the online network
    weights = "q_net_policy" if "q_net_policy" in ckpt else "q_net"
    try:
        q_net.load_state_dict(ckpt[weights])
    except RuntimeError as exc:
        from mjdrive.train.runs.checkpoint import CheckpointError

        raise CheckpointError(
            f"checkpoint {path}: weights do not fit the recorded network "
            f"({exc}); the file is damaged, retrain or use another copy"
        ) from exc
    meta = {k: ckpt.get(k) for k in ("config", "counters", "eval")}
    meta["path"] = path
    meta["weights"] = weights
    return GreedyPolicy(q_net, resolve_device(device), meta)


def pretrained_q_network(name: str) -> tuple[QNetwork, dict]:
    """A shipped policy as a torch :class:`QNetwork` (float32) and its ``meta``.

    Raises:
        ValueError: unknown name (the message lists the shipped ones).
    """
    import torch
    from mjdrive.train.agent.q_network import QNetwork

    from mjdrive.pretrained import load

    policy = load(name)
    q_net = QNetwork(policy.obs_dim, policy.n_actions, policy.hidden)
    arrays = policy.arrays()
    state = {}
    for i in range(len(policy.layers)):
        state[f"net.{2 * i}.weight"] = torch.from_numpy(arrays[f"w{i}"])
        state[f"net.{2 * i}.bias"] = torch.from_numpy(arrays[f"b{i}"])
    q_net.load_state_dict(state)
    return q_net, dict(policy.meta)
