"""What a policy is, without torch: the protocols every policy class implements, and the one
numpy forward pass of a Q-network.

Its own module so that :mod:`mjdrive.pretrained` (a :class:`QPolicy`) and
:mod:`mjdrive.evaluation` (which runs policies and loads ``pretrained:NAME``) both build on
it without importing each other. :mod:`mjdrive.evaluation` re-exports every name.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, TypeAlias, runtime_checkable

import numpy as np

__all__ = ["Action", "Policy", "QPolicy", "mlp_q_values"]

#: An action: an ``int`` for a ``Discrete`` action space, an array for a ``Box`` one.
Action: TypeAlias = int | np.ndarray


@runtime_checkable
class Policy(Protocol):
    """``policy(obs) -> action`` for one observation.

    A policy may also have ``reset()``; :func:`evaluate_policy` calls it at every episode
    start (a controller's state, a tracer's episode count).
    """

    def __call__(self, obs: np.ndarray) -> Action: ...


@runtime_checkable
class QPolicy(Policy, Protocol):
    """A greedy policy of a Q-function: ``argmax_a Q(obs, a)``, batched, with its Q-values."""

    def __call__(self, obs: np.ndarray) -> int:
        """The greedy action of one observation."""
        ...

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions of ``(n, obs_dim)`` observations, shape ``(n,)``."""
        ...

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(obs, a) of every action of one observation, float64."""
        ...


def mlp_q_values(layers: Sequence[tuple[np.ndarray, np.ndarray]], obs: np.ndarray) -> np.ndarray:
    """The forward pass of a ReLU MLP in numpy: ``(n, obs_dim) -> (n, n_actions)``.

    The one numpy forward of the project: :class:`mjdrive.pretrained.PretrainedPolicy` runs
    it in float64, the trainer's ``QNetwork.greedy_numpy`` on float32 views of its weights.
    The arithmetic is that of ``x @ w.T + b`` with ReLU between layers, in the dtype of
    ``obs`` and ``layers``.

    Args:
        layers: ``[(w, b), ...]``, ``w`` of shape ``(out, in)`` (torch's layout).
        obs: ``(n, in)`` observations, already of the dtype to compute in.
    """
    x = obs
    for weight, bias in layers[:-1]:
        x = x @ weight.T
        x += bias
        np.maximum(x, 0.0, out=x)
    weight, bias = layers[-1]
    return x @ weight.T + bias
