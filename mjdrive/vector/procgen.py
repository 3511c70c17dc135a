"""``ProcgenVectorEnv``: N cars of a procgen task, each on its own generated track.

The batched :class:`~mjdrive.vector.TrackVectorEnv` steps N cars of *one* track, its task
logic one numpy pass over the cars. On procedural tracks every car draws its own track at
every reset (each track its own model and checkpoints), so here each car is a whole
:class:`mjdrive.procgen_env.ProcgenTrackEnv`, the single env of the ``TrackProcgen*`` ids,
and the vector env steps them together (the physics on a pool of threads, MuJoCo releasing
the GIL) with the Gymnasium ``VectorEnv`` API and autoreset of ``TrackVectorEnv``. A car is
therefore exactly the single env with the same seed: same tracks, starts and trajectories.
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium
import numpy as np
from gymnasium.vector import AutoresetMode

from mjdrive import procedural
from mjdrive.car import validate_continuous_action
from mjdrive.procedural_set import DEFAULT_NUM_TRACKS
from mjdrive.rules import DIAGNOSTICS
from mjdrive.suite.track_set import DEFAULT_CACHE_SIZE
from mjdrive.track_validation import DEFAULT_WIDTH
from mjdrive.vector import arguments
from mjdrive.vector.pool import StepPool

__all__ = ["ProcgenVectorEnv", "TRACK_KEYS"]

#: The ``info`` keys that name each car's track, besides the task's ``DIAGNOSTICS``.
TRACK_KEYS = ("track_index", "track_seed")


class ProcgenVectorEnv(gymnasium.vector.VectorEnv):
    """N cars of a procgen task, car i drawing its tracks from its own seeded stream.

    ``gymnasium.make_vec("mjdrive/TrackProcgenDynamicStart-v1", num_envs=N, num_tracks=10)``
    returns one. Car i is a :class:`~mjdrive.procgen_env.ProcgenTrackEnv` seeded ``seed + i``
    (``reset(seed=seed)`` or ``task_kwargs["random"]``): at every reset it draws one of the
    ``num_tracks`` tracks of ``split`` and a start on it, and its episodes are the single
    env's with that seed, bit for bit (tests/test_vector_procgen.py).

    Autoreset mode SAME_STEP, as :class:`~mjdrive.vector.TrackVectorEnv` (``final_obs``,
    ``final_info`` and their masks on steps where an episode ended). ``info``: the task's
    keys (docs/TASK.md) and ``track_index`` / ``track_seed`` of each car's current track, as
    ``(N,)`` arrays with their ``_key`` masks.

    Args:
        num_envs: Cars N (>= 1).
        task: ``"fixed_start"`` or ``"dynamic_start"``.
        num_tracks: Tracks in the set the cars draw from; this and the four below are
            :class:`~mjdrive.procgen_env.ProcgenTrackEnv`'s.
        split: ``"train"`` or ``"test"``.
        difficulty: The generator's difficulty.
        track_length: The generated tracks' length (m).
        track_width: Their corridor width (m).
        cache_size: Track envs each car keeps built (about 10 MB each for a 1.5 km track);
            ``num_tracks`` builds every track once per car.
        task_kwargs: As ``ProcgenTrackEnv``'s, the same for every car;
            ``task_kwargs["random"]`` (an int) seeds car i with ``random + i``.
        environment_kwargs: As ``ProcgenTrackEnv``'s, the same for every car.
        num_threads: Threads that step the cars (the results do not depend on it); default
            one per CPU core this process may use, at most N.
        track_indices: ``None`` (draw), or one track index per car: car i always drives
            track ``track_indices[i]`` of the set (its starts still drawn), e.g. every track
            of a set once for an evaluation.
        render_mode: As :class:`~mjdrive.vector.TrackVectorEnv`'s, like the five below.
        render_env_index: The car that :meth:`render` draws.
        camera: The camera it draws from.
        width: The frame's width (pixels).
        height: The frame's height (pixels).
        continuous: The continuous-action task (``Box`` actions) instead of the discrete one.
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        task: str = "fixed_start",
        num_tracks: int = DEFAULT_NUM_TRACKS,
        split: str = "train",
        difficulty: Any = procedural.DEFAULT_DIFFICULTY,
        track_length: float = procedural.DEFAULT_LENGTH,
        track_width: float = DEFAULT_WIDTH,
        cache_size: int = DEFAULT_CACHE_SIZE,
        task_kwargs: dict | None = None,
        environment_kwargs: dict | None = None,
        num_threads: int | None = None,
        track_indices: Any = None,
        render_mode: str | None = None,
        render_env_index: int = 0,
        camera: str = "chase",
        width: int = 320,
        height: int = 240,
        continuous: bool = False,
    ):
        from mjdrive.gym_env import check_render_options
        from mjdrive.procgen_env import ProcgenTrackEnv

        n = arguments.check_count("num_envs", num_envs, "the number of cars")
        if num_threads is None:
            threads = min(arguments.cpu_count(), n)
        else:
            threads = min(arguments.check_count("num_threads", num_threads, "threads"), n)
        self.width, self.height = check_render_options(render_mode, camera, width, height)
        kwargs = dict(task_kwargs or {})
        seed = kwargs.pop("random", None)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
            raise ValueError(
                f"task_kwargs['random'] must be None or an int (car i is seeded with "
                f"random + i), got {type(seed).__name__}; or pass reset(seed=...)"
            )
        self.cars = [
            ProcgenTrackEnv(
                task,
                num_tracks,
                split,
                difficulty,
                track_length,
                track_width,
                cache_size,
                task_kwargs={**kwargs, "random": None if seed is None else int(seed) + i},
                environment_kwargs=environment_kwargs,
                continuous=continuous,
            )
            for i in range(n)
        ]
        self.track_indices = _track_indices(track_indices, n, len(self.cars[0].tracks))
        first = self.cars[0]
        self.num_envs, self.task_name, self.continuous = n, first.task_name, first.continuous
        self.render_mode, self.render_env_index, self.camera = render_mode, render_env_index, camera
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = gymnasium.vector.utils.batch_space(first.observation_space, n)
        self.action_space = gymnasium.vector.utils.batch_space(first.action_space, n)
        self.metadata = dict(self.metadata, render_fps=first.metadata["render_fps"])
        self.paused = np.zeros(n, dtype=bool)
        shape = tuple(first.observation_space.shape or ())
        self._obs = np.zeros((n, *shape), dtype=np.float32)
        self._actions: Any = None
        self._steps: list[Any] = [None] * n
        self._pool = StepPool(self._step_car, threads)
        self._started = False
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False

    @property
    def tracks(self):
        """The :class:`~mjdrive.procedural_set.TrackSet` every car draws from."""
        return self.cars[0].tracks

    @property
    def num_threads(self) -> int:
        """Threads that step the cars (the calling thread included)."""
        return self._pool.num_threads

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Resets every car (or those of ``options["reset_mask"]``, a bool ``(N,)`` array).

        Args:
            seed: ``None`` (each car's stream goes on), an int (car i gets ``seed + i``) or a
                list of N ints or ``None``.
            options: Only ``reset_mask`` is read.

        Returns:
            ``(obs (N, 10) float32, info)``; with a mask, the other cars' rows of ``obs`` are
            their current observations and their ``info`` masks are False.
        """
        n = self.num_envs
        seeds = arguments.seeds(seed, n)
        mask = self._all
        if options and "reset_mask" in options:
            mask = arguments.reset_mask(options, n, self._started)
        rows = np.flatnonzero(mask)
        infos = {}
        for i in rows:
            self._obs[i], infos[i] = self._reset_car(int(i), seeds[i])
        self.paused[rows] = False
        self._started = True
        return self._obs.copy(), self._info(infos, mask.copy() if mask is not self._all else mask)

    def step(self, actions):
        """Steps every car that is not paused; ended episodes reset in the same step.

        Args:
            actions: ``(N,)`` ints in 0..6, or ``(N, 2)`` ``(speed, steer)`` pairs for a
                continuous task.

        Returns:
            ``(obs (N, 10) float32, rewards (N,) float64, terminated (N,) bool, truncated
            (N,) bool, info)``.
        """
        if self.closed:
            raise RuntimeError("step() on a closed ProcgenVectorEnv")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._actions = self._check_actions(actions)
        self._pool.run(self.num_envs)
        n = self.num_envs
        reward = np.zeros(n)
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        infos, final_obs, final_infos = {}, np.full(n, None, dtype=object), {}
        for i, result in enumerate(self._steps):
            if result is None:  # paused
                infos[i] = None
                continue
            obs, reward[i], terminated[i], truncated[i], infos[i] = result
            self._obs[i] = obs
            if terminated[i] or truncated[i]:
                final_obs[i], final_infos[i] = np.array(obs), infos[i]
                self._obs[i], infos[i] = self._reset_car(i, None)
        info = self._info(infos, self._all)
        if final_infos:
            ended = terminated | truncated
            info["final_obs"], info["_final_obs"] = final_obs, ended
            info["final_info"], info["_final_info"] = self._info(final_infos, ended), ended.copy()
        return self._obs.copy(), reward, terminated, truncated, info

    def pause(self, mask) -> None:
        """Stops stepping the cars of ``mask`` (a bool ``(N,)`` array) until a :meth:`reset`
        resets them (as :meth:`mjdrive.vector.TrackVectorEnv.pause`).

        Raises:
            ValueError: ``mask`` is not a bool array of shape ``(N,)``.
        """
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(
                f"pause() takes a bool array of shape ({self.num_envs},), got {mask!r}"
            )
        self.paused |= mask

    def render(self):
        """The frame of car :attr:`render_env_index` (``(height, width, 3)`` uint8).

        Raises:
            RuntimeError: ``render_mode`` is not ``"rgb_array"``.
            ValueError: ``render_env_index`` is not a car index.
        """
        if self.render_mode != "rgb_array":
            raise RuntimeError("render() needs render_mode='rgb_array' at construction")
        i = arguments.car_index(self.render_env_index, self.num_envs)
        from mjdrive.render import render_frame

        return render_frame(
            self.cars[i].physics, camera=self.camera, width=self.width, height=self.height
        )

    def close_extras(self, **kwargs) -> None:
        """Stops the worker threads and closes the cars' envs."""
        self._pool.close()
        for car in self.cars:
            car.close()

    def __del__(self):
        if not getattr(self, "closed", True) and hasattr(self, "_pool"):
            try:
                self._pool.close(wait=False)
            except Exception:  # noqa: BLE001 - nothing to do about it at interpreter exit
                pass

    # ------------------------------------------------------------------ resume support
    def get_rng_state(self) -> list[dict]:
        """Each car's random state of its track and start draws, for resume."""
        return [car.get_rng_state() for car in self.cars]

    def set_rng_state(self, states: list[dict]) -> None:
        """Restores :meth:`get_rng_state`.

        Raises:
            ValueError: ``states`` is not a list of one :meth:`get_rng_state` entry per car
                (nothing is restored then).
        """
        from mjdrive.gym_env import check_rng_state

        if not isinstance(states, (list, tuple)) or len(states) != self.num_envs:
            got = f"{len(states)}" if isinstance(states, (list, tuple)) else type(states).__name__
            raise ValueError(f"expected a list of {self.num_envs} car states, got {got}")
        for i, state in enumerate(states):
            check_rng_state(state, f"car {i}'s state")
        for car, state in zip(self.cars, states, strict=True):
            car.set_rng_state(state)

    # ------------------------------------------------------------------ internals
    def _check_actions(self, actions) -> np.ndarray:
        if self.continuous:
            batch = validate_continuous_action(actions, batched=True)
            if batch.shape != (self.num_envs, 2):
                raise ValueError(
                    f"actions must be an array of shape ({self.num_envs}, 2), one (speed, "
                    f"steer) pair per car, got shape {batch.shape}"
                )
            return batch
        return arguments.discrete_actions(actions, self.num_envs)

    def _step_car(self, thread: int, i: int) -> None:
        """One car's step (on a pool thread; the cars share nothing)."""
        if self.paused[i]:
            self._steps[i] = None
            return
        action = self._actions[i]
        self._steps[i] = self.cars[i].step(action if self.continuous else int(action))

    def _reset_car(self, i: int, seed: int | None) -> tuple[np.ndarray, dict]:
        options = None if self.track_indices is None else {"track_index": self.track_indices[i]}
        return self.cars[i].reset(seed=seed, options=options)

    def _info(self, infos: dict, mask: np.ndarray) -> dict:
        """The cars' info dicts (``None`` or absent: a car left out) as ``(N,)`` arrays."""
        given = [d for d in infos.values() if d is not None]
        info = {}
        for key in (*DIAGNOSTICS, *TRACK_KEYS):
            kind = np.asarray(given[0][key]).dtype if given else np.float64
            column = np.zeros(self.num_envs, dtype=kind)
            for i, d in infos.items():
                if d is not None:
                    column[i] = d[key]
            info[key], info["_" + key] = column, mask
        return info


def _track_indices(value, n: int, num_tracks: int) -> list[int] | None:
    """``track_indices`` checked: ``None`` or one index in ``0..num_tracks - 1`` per car."""
    if value is None:
        return None
    out = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if out is None or len(out) != n:
        raise ValueError(
            f"track_indices must be None or a list of one track index per car ({n}), got {value!r}"
        )
    for i in out:
        if (
            isinstance(i, bool)
            or not isinstance(i, numbers.Integral)
            or not 0 <= int(i) < num_tracks
        ):
            raise ValueError(
                f"track_indices: {i!r} is not a track of the set (0..{num_tracks - 1}); "
                "raise num_tracks or pick indices below it"
            )
    return [int(i) for i in out]
