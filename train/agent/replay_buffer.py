"""A preallocated numpy ring buffer of transitions (bounded memory, uniform sampling)."""

from __future__ import annotations

import numpy as np

__all__ = ["ReplayBuffer"]


class ReplayBuffer:
    """Fixed-capacity FIFO replay memory.

    All arrays are allocated once; once full, the oldest transition is overwritten. Storage per
    transition is ``2 * obs_dim * 4`` (obs, next_obs as float32) + 1 (action, uint8) + 4
    (reward, float32) + 1 (terminated, bool) bytes: 86 bytes for the 10-float state, so
    1 000 000 transitions take 86 MB (see :meth:`nbytes`).

    ``done`` stores *terminated* only (collision / goal); a time-limit truncation is stored with
    ``done = False`` so that the Bellman target still bootstraps from ``next_obs``.

    Args:
        capacity: maximum number of transitions kept.
        obs_dim: length of the flat observation.
        seed: seed of the sampling generator (``numpy.random.Generator``).
    """

    def __init__(self, capacity: int, obs_dim: int, seed: int | None = None) -> None:
        if capacity <= 0:
            raise ValueError(f"ReplayBuffer capacity must be > 0, got {capacity}")
        self.capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((self.capacity, self.obs_dim), dtype=np.float32)
        self.actions = np.zeros(self.capacity, dtype=np.uint8)
        self.rewards = np.zeros(self.capacity, dtype=np.float32)
        self.dones = np.zeros(self.capacity, dtype=np.bool_)
        self.pos = 0
        self.size = 0
        self.rng = np.random.default_rng(seed)

    @staticmethod
    def bytes_per_transition(obs_dim: int) -> int:
        """Bytes one stored transition takes."""
        return 2 * obs_dim * 4 + 1 + 4 + 1

    @property
    def nbytes(self) -> int:
        """Bytes held by the preallocated arrays (independent of how full it is)."""
        return sum(
            a.nbytes for a in (self.obs, self.next_obs, self.actions, self.rewards, self.dones)
        )

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action, reward, next_obs, done) -> None:
        """Add a batch of transitions (leading dimension = number of envs).

        Args:
            obs: ``(n, obs_dim)`` observations.
            action: ``(n,)`` integer actions.
            reward: ``(n,)`` rewards.
            next_obs: ``(n, obs_dim)`` next observations (the final one on episode end).
            done: ``(n,)`` terminated flags (not truncated).
        """
        obs = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        n = obs.shape[0]
        if n > self.capacity:  # keep only the newest `capacity`
            sl = slice(n - self.capacity, n)
            return self.add(
                obs[sl],
                np.asarray(action).reshape(-1)[sl],
                np.asarray(reward).reshape(-1)[sl],
                np.asarray(next_obs).reshape(-1, self.obs_dim)[sl],
                np.asarray(done).reshape(-1)[sl],
            )
        pos = self.pos
        # a slice where the batch does not wrap: the actor adds every vector step
        idx = (
            slice(pos, pos + n)
            if pos + n <= self.capacity
            else (pos + np.arange(n)) % self.capacity
        )
        self.obs[idx] = obs
        self.next_obs[idx] = np.asarray(next_obs, dtype=np.float32).reshape(-1, self.obs_dim)
        self.actions[idx] = np.asarray(action).reshape(-1)
        self.rewards[idx] = np.asarray(reward, dtype=np.float32).reshape(-1)
        self.dones[idx] = np.asarray(done, dtype=np.bool_).reshape(-1)
        self.pos = int((pos + n) % self.capacity)
        self.size = int(min(self.size + n, self.capacity))

    def sample_indices(self, batch_size: int) -> np.ndarray:
        """Uniform indices (with replacement) over the stored transitions."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty ReplayBuffer")
        return self.rng.integers(0, self.size, size=batch_size)

    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """A uniform random batch as a dict of numpy arrays.

        Returns:
            ``obs (B, obs_dim) float32, actions (B,) int64, rewards (B,) float32,
            next_obs (B, obs_dim) float32, dones (B,) float32``.
        """
        i = self.sample_indices(batch_size)
        return {
            "obs": self.obs[i],
            "actions": self.actions[i].astype(np.int64),
            "rewards": self.rewards[i],
            "next_obs": self.next_obs[i],
            "dones": self.dones[i].astype(np.float32),
        }

    # --- persistence (only the filled part is saved) -----------------------------------------
    def state_dict(self) -> dict:
        """Contents and sampling RNG state, for ``--save-buffer`` checkpoints."""
        n = self.size
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "pos": self.pos,
            "size": n,
            "obs": self.obs[:n].copy(),
            "next_obs": self.next_obs[:n].copy(),
            "actions": self.actions[:n].copy(),
            "rewards": self.rewards[:n].copy(),
            "dones": self.dones[:n].copy(),
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        """Restore from :meth:`state_dict` (capacity and obs_dim must match)."""
        if int(state["obs_dim"]) != self.obs_dim or int(state["capacity"]) != self.capacity:
            raise ValueError(
                f"saved replay buffer has capacity={state['capacity']} obs_dim="
                f"{state['obs_dim']}, this run has capacity={self.capacity} "
                f"obs_dim={self.obs_dim}; resume with the same buffer_size"
            )
        n = int(state["size"])
        for name in ("obs", "next_obs", "actions", "rewards", "dones"):
            getattr(self, name)[:n] = np.asarray(state[name])
        self.size = n
        self.pos = int(state["pos"])
        self.rng.bit_generator.state = state["rng"]
