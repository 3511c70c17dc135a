"""Exploration schedules: the power-law epsilon decay of the paper's eq. 9.

    eps(k) = 1                                             for k <= K_explore
    eps(k) = max(eps_min, eps0 * (1 - (k - K_explore) / (k_max - K_explore)) ** p)   after

with K_explore = 1000 episodes, eps0 = 0.95 and k the 1-based episode number (section 4.4.2).
Past k_max the base is clamped at 0, so eps stays at eps_min. An optional fine-tune phase
(section 5.3) replaces the decay by a fixed small epsilon (the paper's 1 %) once the agent has
completed its first full traversal.

The learning rate can follow a linear decay in env steps (:func:`linear_lr`), the shape
Stable-Baselines3's ``get_linear_fn`` gives: constant, then a straight line, then constant.
"""

from __future__ import annotations

import math

__all__ = ["epsilon_eq9", "EpsilonSchedule", "linear_lr"]


def epsilon_eq9(
    k: int,
    *,
    exploration: int = 1000,
    k_max: int = 40_000,
    power: float = 2.0,
    eps_start: float = 0.95,
    eps_min: float = 0.05,
) -> float:
    """Epsilon of eq. 9 for the 1-based episode (or step) number ``k``.

    Args:
        k: 1-based episode number (or env step number for a step-driven schedule).
        exploration: ``eps = 1`` for ``k <= exploration`` (the paper's first 1000 episodes).
        k_max: the ``k_max`` of eq. 9; eps reaches ``eps_min`` at the latest here.
        power: the power-law exponent ``p``.
        eps_start: eps at ``k = exploration + 1`` (the paper's 0.95).
        eps_min: floor.

    Returns:
        Epsilon in ``[eps_min, 1]``.
    """
    if k <= exploration:
        return 1.0
    frac = (k - exploration) / max(k_max - exploration, 1)
    base = min(max(1.0 - frac, 0.0), 1.0)
    return max(eps_min, eps_start * math.pow(base, power))


class EpsilonSchedule:
    """Eq. 9 plus the optional fixed-epsilon fine-tune phase.

    Args:
        exploration: see :func:`epsilon_eq9`.
        k_max: see :func:`epsilon_eq9`.
        power: see :func:`epsilon_eq9`.
        eps_start: see :func:`epsilon_eq9`.
        eps_min: see :func:`epsilon_eq9`.
        fine_tune_eps: epsilon used once :attr:`fine_tune_from` is set (``None`` disables).
    """

    def __init__(
        self,
        exploration: int = 1000,
        k_max: int = 40_000,
        power: float = 2.0,
        eps_start: float = 0.95,
        eps_min: float = 0.05,
        fine_tune_eps: float | None = 0.01,
    ) -> None:
        self.exploration = exploration
        self.k_max = k_max
        self.power = power
        self.eps_start = eps_start
        self.eps_min = eps_min
        self.fine_tune_eps = fine_tune_eps
        #: 1-based episode from which the fine-tune epsilon applies (set by the trainer after
        #: the first full traversal); ``None`` while still on the eq. 9 decay.
        self.fine_tune_from: int | None = None

    def __call__(self, k: int) -> float:
        """Epsilon for the 1-based counter value ``k``."""
        if (
            self.fine_tune_eps is not None
            and self.fine_tune_from is not None
            and k >= self.fine_tune_from
        ):
            return self.fine_tune_eps
        return epsilon_eq9(
            k,
            exploration=self.exploration,
            k_max=self.k_max,
            power=self.power,
            eps_start=self.eps_start,
            eps_min=self.eps_min,
        )


def linear_lr(step: int, *, lr: float, lr_final: float, start: int, steps: int) -> float:
    """Learning rate at env step ``step``: ``lr`` until ``start``, then a straight line to
    ``lr_final`` over ``steps`` env steps, then ``lr_final``. ``steps == 0``: always ``lr``.

    A function of the env-step counter, so a resumed run sets exactly the rate it would have
    had without the interruption.
    """
    if steps <= 0 or step <= start:
        return lr
    frac = min((step - start) / steps, 1.0)
    return lr + frac * (lr_final - lr)
