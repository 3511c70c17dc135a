"""Memory the actor and the learner share in the actor-learner: replay, weights, counters.

Everything lives in torch tensors moved to shared memory (``share_memory_()``), so the same
objects work between two threads and, passed as ``torch.multiprocessing`` process arguments,
between two processes without copies. There are no locks a dead peer could leave held:
readers of data written concurrently use a sequence counter (odd while a write is under way)
and retry.

* :class:`SharedReplayBuffer`: the :class:`ReplayBuffer` ring on shared memory. One writer
  (the actor's ``add``), one reader (the learner's ``sample``).
* :class:`SharedWeights`: the Q-network's parameters, published by the learner and pulled by
  the actor.
* :class:`Control`: the counters and flags both sides read (env steps, updates due and done,
  stop, snapshot requests, training statistics).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from mjdrive.train.agent.replay_buffer import ReplayBuffer

__all__ = ["SharedReplayBuffer", "SharedWeights", "Control"]


class SharedReplayBuffer(ReplayBuffer):
    """:class:`ReplayBuffer` whose arrays and position live in shared memory.

    Picklable for ``torch.multiprocessing`` (the arrays are shared, not copied; the sampling
    generator travels by value). ``sample`` retries its gather when an ``add`` ran during it,
    so a batch never mixes the halves of an overwritten transition.

    Args:
        capacity: maximum number of transitions kept.
        obs_dim: length of the flat observation.
        seed: seed of the sampling generator.
    """

    def __init__(self, capacity: int, obs_dim: int, seed: int | None = None) -> None:
        if capacity <= 0:
            raise ValueError(f"ReplayBuffer capacity must be > 0, got {capacity}")
        self.capacity, self.obs_dim = int(capacity), int(obs_dim)
        c, d = self.capacity, self.obs_dim
        self._tensors = {
            "obs": torch.zeros((c, d), dtype=torch.float32),
            "next_obs": torch.zeros((c, d), dtype=torch.float32),
            "actions": torch.zeros(c, dtype=torch.uint8),
            "rewards": torch.zeros(c, dtype=torch.float32),
            "dones": torch.zeros(c, dtype=torch.bool),
            "meta": torch.zeros(3, dtype=torch.int64),  # pos, size, write sequence
        }
        for t in self._tensors.values():
            t.share_memory_()
        self._bind()
        self.rng = np.random.default_rng(seed)

    def _bind(self) -> None:
        t = self._tensors
        self.obs, self.next_obs = t["obs"].numpy(), t["next_obs"].numpy()
        self.actions, self.rewards = t["actions"].numpy(), t["rewards"].numpy()
        self.dones, self._meta = t["dones"].numpy(), t["meta"].numpy()

    def __getstate__(self) -> dict:
        return {
            "capacity": self.capacity,
            "obs_dim": self.obs_dim,
            "tensors": self._tensors,
            "rng": self.rng.bit_generator.state,
        }

    def __setstate__(self, st: dict) -> None:
        self.capacity, self.obs_dim, self._tensors = st["capacity"], st["obs_dim"], st["tensors"]
        self._bind()
        self.rng = np.random.default_rng()
        self.rng.bit_generator.state = st["rng"]

    @property
    def pos(self) -> int:  # type: ignore[override]
        return int(self._meta[0])

    @pos.setter
    def pos(self, value: int) -> None:
        self._meta[0] = value

    @property
    def size(self) -> int:  # type: ignore[override]
        return int(self._meta[1])

    @size.setter
    def size(self, value: int) -> None:
        self._meta[1] = value

    def add(self, obs, action, reward, next_obs, done) -> None:
        """As :meth:`ReplayBuffer.add`, marking the write for concurrent samplers."""
        self._meta[2] += 1  # odd: a write is under way
        try:
            super().add(obs, action, reward, next_obs, done)
        finally:
            self._meta[2] += 1

    def sample(self, batch_size: int) -> dict[str, np.ndarray]:
        """As :meth:`ReplayBuffer.sample`; the gather is repeated while a write overlaps it."""
        i = self.sample_indices(batch_size)
        for _ in range(1000):
            seq = int(self._meta[2])
            if seq % 2:  # a write is under way: let the writer finish
                time.sleep(0)
                continue
            out = self._gather(i)
            if int(self._meta[2]) == seq:
                return out
        return self._gather(i)  # a writer that never finishes: take this gather

    def _gather(self, i: np.ndarray) -> dict[str, np.ndarray]:
        return {
            "obs": self.obs[i],
            "actions": self.actions[i].astype(np.int64),
            "rewards": self.rewards[i],
            "next_obs": self.next_obs[i],
            "dones": self.dones[i].astype(np.float32),
        }


class SharedWeights:
    """A flat shared copy of a Q-network's parameters with a version number.

    The learner :meth:`publish`es, the actor :meth:`pull`s when the version moved on. The
    actor checks the version once per vector step, so the check reads a numpy view of it
    (a torch index costs many times more) and the per-parameter views are built once.

    Args:
        q_net: the network whose parameter shapes are shared.
    """

    def __init__(self, q_net: torch.nn.Module) -> None:
        shapes = [tuple(p.shape) for p in q_net.parameters()]
        self.flat = torch.zeros(sum(int(np.prod(s)) for s in shapes), dtype=torch.float32)
        self.flat.share_memory_()
        self.version = torch.zeros(1, dtype=torch.int64).share_memory_()  # odd: writing
        self._shapes = shapes
        self._bind()

    def _bind(self) -> None:
        self._seq = self.version.numpy()
        self._views, k = [], 0
        for shape in self._shapes:
            n = int(np.prod(shape))
            self._views.append(self.flat[k : k + n].view(shape))
            k += n

    def __getstate__(self) -> dict:
        return {"flat": self.flat, "version": self.version, "shapes": self._shapes}

    def __setstate__(self, st: dict) -> None:
        self.flat, self.version, self._shapes = st["flat"], st["version"], st["shapes"]
        self._bind()

    @torch.no_grad()
    def publish(self, q_net: torch.nn.Module) -> None:
        """Copy ``q_net``'s parameters in (the learner side)."""
        self._seq[0] += 1
        for dst, p in zip(self._views, q_net.parameters(), strict=True):
            dst.copy_(p.detach())
        self._seq[0] += 1

    @torch.no_grad()
    def pull(self, q_net: torch.nn.Module, have: int) -> int:
        """Copy the parameters into ``q_net`` if a newer complete version than ``have`` is
        there (the actor side). Returns the version ``q_net`` now holds."""
        v = self.current
        if v == have or v % 2:
            return have
        for p, src in zip(q_net.parameters(), self._views, strict=True):
            p.copy_(src)
        return v if self.current == v else have  # torn: take it again next time

    @property
    def current(self) -> int:
        """The version number now (odd while a publish is under way)."""
        return int(self._seq[0])


class Control:
    """Counters and flags of the actor-learner in shared memory.

    Integers: ``env_steps``, ``updates_due`` and ``fine_tune`` (the actor), ``updates_done``
    and ``running`` (the learner), ``stop`` (the actor), ``snapshot_req`` /
    ``snapshot_done`` (a request number each side moves on). Floats (the learner):
    cumulative ``loss_sum``, ``q_sum``, ``n_stats``, the current ``lr``, the seconds the
    learner spent waiting for data and the CPU seconds its thread used.
    """

    INTS = (
        "env_steps",
        "updates_due",
        "updates_done",
        "stop",
        "snapshot_req",
        "snapshot_done",
        "running",
        "fine_tune",
    )
    FLOATS = ("loss_sum", "q_sum", "n_stats", "lr", "learner_wait_s", "learner_cpu_s")

    def __init__(self) -> None:
        self.ints = torch.zeros(len(self.INTS), dtype=torch.int64).share_memory_()
        self.floats = torch.zeros(len(self.FLOATS), dtype=torch.float64).share_memory_()
        self._bind()

    def _bind(self) -> None:
        self._i, self._f = self.ints.numpy(), self.floats.numpy()

    def __getstate__(self) -> dict:
        return {"ints": self.ints, "floats": self.floats}

    def __setstate__(self, st: dict) -> None:
        self.ints, self.floats = st["ints"], st["floats"]
        self._bind()

    def get(self, name: str) -> float:
        """The current value of ``name`` (int for the integer fields)."""
        if name in self.INTS:
            return int(self._i[self.INTS.index(name)])
        return float(self._f[self.FLOATS.index(name)])

    def set(self, name: str, value: float) -> None:
        """Set ``name``."""
        if name in self.INTS:
            self._i[self.INTS.index(name)] = int(value)
        else:
            self._f[self.FLOATS.index(name)] = float(value)

    def add(self, name: str, value: float) -> None:
        """Add ``value`` to ``name`` (one writer per field)."""
        self.set(name, self.get(name) + value)
