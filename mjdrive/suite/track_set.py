"""Episodes over a set of tracks: each reset draws a track and runs that track's env.

:class:`TrackSetEnvironment` is a ``dm_env.Environment`` holding one
``dm_control.rl.control.Environment`` of the ``track`` domain per track it has drawn, in a
bounded cache; the ``procgen`` domain (:mod:`mjdrive.suite.procgen`) builds it over a
:class:`mjdrive.procedural_set.TrackSet`.
"""

from __future__ import annotations

import collections
from collections.abc import Callable

import dm_env
import numpy as np

from mjdrive import checks

__all__ = ["DEFAULT_CACHE_SIZE", "TrackSetEnvironment"]

#: Track envs kept built (each its compiled model, wall pool and task: a few MB).
DEFAULT_CACHE_SIZE = 32


class TrackSetEnvironment(dm_env.Environment):
    """A ``track`` task whose every episode runs on a track drawn from a set.

    Each :meth:`reset` draws a track index uniformly from :attr:`random` and a seed for that
    track's task (its start draws and jitter) from the same stream, then resets that
    track's env. So an episode depends on :attr:`random` alone, never on what the cache
    held: a track's env (its compiled MuJoCo model, wall pool and task) is built the first
    time the track is drawn and kept while it is among the ``cache_size`` most recently
    drawn; one evicted is built again when drawn again (the same env: built from the same
    track and options).

    Args:
        tracks: The set: ``len(tracks)``, ``tracks.track(i)`` and ``tracks.seed(i)`` (a
            :class:`mjdrive.procedural_set.TrackSet`).
        make_env: Builds the env of one :class:`~mjdrive.centerline.Track` (a task factory
            of :mod:`mjdrive.suite.track` with its options bound).
        random: Seed or ``np.random.RandomState`` of the track draws.
        cache_size: Track envs kept built (>= 1).

    Attributes:
        track_index: The index in the set of the current episode's track.
        builds: Track envs built so far (the cache's misses).

    ``task``, ``physics`` and the specs are the current track's (all tracks share the
    specs); before the first reset, track 0's.
    """

    def __init__(
        self,
        tracks,
        make_env: Callable,
        random=None,
        cache_size: int = DEFAULT_CACHE_SIZE,
    ):
        random = checks.seed("random", random)
        self.random: np.random.RandomState = (
            random if isinstance(random, np.random.RandomState) else np.random.RandomState(random)
        )
        self.cache_size = checks.integer("cache_size (track envs kept)", cache_size, minimum=1)
        self.tracks = tracks
        self._make_env = make_env
        self._envs: collections.OrderedDict[int, dm_env.Environment] = collections.OrderedDict()
        self.builds = 0
        self.track_index = 0
        self._env = self._env_of(0)  # the options are checked here, and the specs known

    @property
    def track_seed(self) -> int:
        """The generator seed of the current episode's track."""
        return int(self.tracks.seed(self.track_index))

    @property
    def task(self):
        """The current track's ``TrackTask`` (``diagnostics``, ``track``, ``rules``)."""
        return self._env.task

    @property
    def physics(self):
        return self._env.physics

    def _env_of(self, index: int):
        env = self._envs.get(index)
        if env is None:
            env = self._make_env(self.tracks.track(index))
            self.builds += 1
            self._envs[index] = env
            while len(self._envs) > self.cache_size:
                _, old = self._envs.popitem(last=False)
                old.close()
        else:
            self._envs.move_to_end(index)
        return env

    def build(self, indices=None) -> None:
        """Builds the envs of tracks ``indices`` now (default: as many as the cache holds,
        from track 0), so that no later reset waits for one (benchmarks time it so)."""
        if indices is None:
            indices = range(min(len(self.tracks), self.cache_size))
        for index in indices:
            self._env_of(int(index))

    def reset(self, track_index: int | None = None) -> dm_env.TimeStep:
        """Starts an episode on a drawn track, or on track ``track_index`` of the set.

        The draw is made either way (a given index replaces the drawn one), so that the
        stream, and with it every later episode, does not depend on which resets chose.

        Raises:
            ValueError: ``track_index`` is not an index of the set.
        """
        index = int(self.random.randint(len(self.tracks)))
        task_seed = int(self.random.randint(2**32, dtype=np.int64))
        if track_index is not None:
            index = checks.integer("track_index", track_index, minimum=0)
            if index >= len(self.tracks):
                raise ValueError(
                    f"track_index must be a track of the set, 0..{len(self.tracks) - 1}, "
                    f"got {index}"
                )
        env = self._env_of(index)
        env.task.random.seed(task_seed)
        self._env, self.track_index = env, index
        return env.reset()

    def step(self, action) -> dm_env.TimeStep:
        return self._env.step(action)

    def observation_spec(self):
        return self._env.observation_spec()

    def action_spec(self):
        return self._env.action_spec()

    def control_timestep(self) -> float:
        return self._env.control_timestep()

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()
