"""n-step returns: turns each env's stream of 1-step transitions into n-step ones."""

from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["NStepAccumulator"]


class NStepAccumulator:
    """Per-env queues of the last ``n`` steps; emits ``(obs, action, G, next_obs, done)``.

    ``G = r_0 + gamma r_1 + ... + gamma^(n-1) r_(n-1)`` and ``next_obs`` is the observation
    ``n`` steps later, so the learner bootstraps with ``gamma ** n``. When an episode
    *terminates* (collision, goal, stall) every queued step is emitted with its shorter
    return and ``done = True`` (no bootstrap, so the shorter horizon needs no other
    discount). When it is only *truncated* (time limit) the queued steps younger than ``n``
    are dropped instead: they would need a different bootstrap discount, and truncations are
    rare. With ``n = 1`` the output equals the input.
    """

    def __init__(self, n_envs: int, n: int, gamma: float) -> None:
        if n < 1:
            raise ValueError(f"n-step length must be >= 1, got {n}")
        self.n, self.gamma = int(n), float(gamma)
        self.queues = [deque() for _ in range(n_envs)]

    def push(
        self, i: int, obs, action: int, reward: float, next_obs, terminated: bool, truncated: bool
    ) -> list[tuple]:
        """Adds env ``i``'s step; returns the transitions that are now complete."""
        q = self.queues[i]
        q.append((np.array(obs, dtype=np.float32), int(action), float(reward)))
        out = []
        if terminated:
            while q:
                out.append(self._emit(q, next_obs, True))
                q.popleft()
        else:
            if len(q) == self.n:
                out.append(self._emit(q, next_obs, False))
                q.popleft()
            if truncated:
                q.clear()
        return out

    def _emit(self, q: deque, next_obs, done: bool) -> tuple:
        g = 0.0
        for k, (_, _, r) in enumerate(q):
            g += self.gamma**k * r
        obs0, a0, _ = q[0]
        return obs0, a0, g, np.array(next_obs, dtype=np.float32), done
