"""The trainer's environments: one factory for the training vector env, and env RNG state.

The actor steps a Gymnasium ``VectorEnv`` in autoreset mode ``SAME_STEP``: when an episode
ends, the env resets within the same ``step()``, the returned observation is the reset one and
``info["final_obs"]`` / ``info["final_info"]`` (masks ``_final_obs`` / ``_final_info``) carry
the step that ended it. :func:`make_vector_env` is the one place that builds it: the batched,
threaded ``mjdrive.vector.TrackVectorEnv`` for the run's own track (bit-identical to single
envs, docs/VECTOR.md), or a ``SyncVectorEnv`` of the envs an ``env_fn`` override makes.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from mjdrive.evaluation import make_env
from mjdrive.procedural_set import DEFAULT_NUM_TRACKS
from mjdrive.procgen_env import PROCGEN_TRACK, split_set_options

__all__ = [
    "EnvFn",
    "SeededEnv",
    "check_spaces",
    "check_env",
    "gym_env_fn",
    "default_env_fn",
    "make_vector_env",
    "make_eval_envs",
    "make_test_track_envs",
    "get_env_rng_states",
    "set_env_rng_states",
]

EnvFn = Callable[[str, int], Any]
"""``env_fn(start, seed) -> env``: one Gymnasium env (``reset``, ``step``, spaces), optionally
with ``get_rng_state`` / ``set_rng_state`` (resume) and ``close``."""


class SeededEnv(gymnasium.Wrapper):
    """A Gymnasium env whose first ``reset()`` uses ``seed`` (later ones continue its RNG),
    with ``get_rng_state`` / ``set_rng_state`` of its ``np_random`` for resume.

    What ``random=seed`` is to an mjdrive task, for an env built by ``gymnasium.make``.
    """

    def __init__(self, env: gymnasium.Env, seed: int) -> None:
        super().__init__(env)
        self._seed: int | None = int(seed)
        self.action_space.seed(int(seed))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        if seed is None:
            seed, self._seed = self._seed, None
        else:
            self._seed = None
        return self.env.reset(seed=seed, options=options)

    def get_rng_state(self) -> dict:
        return {"np_random": self.env.unwrapped.np_random.bit_generator.state, "seed": self._seed}

    def set_rng_state(self, state: dict) -> None:
        rng = np.random.Generator(np.random.PCG64())
        rng.bit_generator.state = state["np_random"]
        self.env.unwrapped.np_random = rng
        self._seed = None if state.get("seed") is None else int(state["seed"])


def check_spaces(observation_space: spaces.Space, action_space: spaces.Space, env: str) -> None:
    """Raise ValueError unless the spaces are what the DQN handles: a ``Discrete`` action
    space and a 1-D ``Box`` observation (the message names the space and the fix)."""
    if not isinstance(action_space, spaces.Discrete):
        raise ValueError(
            f"env {env} has the action space {action_space}; the DQN needs a Discrete action "
            "space (one Q-value per action): choose an env with discrete actions, or wrap "
            "this one in gymnasium.wrappers.DiscretizeAction (pass your own env with "
            "train(cfg, env_fn=...))"
        )
    if not (isinstance(observation_space, spaces.Box) and len(observation_space.shape) == 1):
        raise ValueError(
            f"env {env} has the observation space {observation_space}; the DQN's MLP needs "
            "a 1-D Box observation: wrap the env in gymnasium.wrappers.FlattenObservation "
            "(pass your own env with train(cfg, env_fn=...))"
        )


def gym_env_fn(env_id: str, env_kwargs: dict | None = None) -> EnvFn:
    """``env_fn`` building ``gymnasium.make(env_id, **env_kwargs)`` envs (``start`` is
    ignored), each a :class:`SeededEnv` of its seed.

    Raises:
        ValueError: ``env_id`` is not registered (the message names it and the fix).
    """
    kwargs = dict(env_kwargs or {})

    def env_fn(start: str, seed: int):
        try:
            env = gymnasium.make(env_id, **kwargs)
        except gymnasium.error.Error as exc:
            raise ValueError(
                f"--env-id {env_id}: gymnasium.make failed ({type(exc).__name__}: {exc}); "
                "give a registered id (e.g. CartPole-v1) and import the package that "
                "registers it"
            ) from exc
        return SeededEnv(env, seed)

    return env_fn


def check_env(env_id: str, env_kwargs: dict | None = None) -> None:
    """Make one ``env_id`` env and :func:`check_spaces` it (then close it).

    Raises:
        ValueError: an unknown id or spaces the DQN cannot handle (named, with the fix).
    """
    env = gym_env_fn(env_id, env_kwargs)("fixed", 0)
    try:
        check_spaces(env.observation_space, env.action_space, env_id)
    finally:
        env.close()


def default_env_fn(cfg) -> EnvFn:
    """The run's ``env_fn``: ``gymnasium.make`` envs of ``cfg.env_id`` (:func:`gym_env_fn`),
    or mjdrive envs on ``cfg.track`` with the run's task and env kwargs."""
    if cfg.env_id:
        return gym_env_fn(cfg.env_id, cfg.env_kwargs)

    def env_fn(start: str, seed: int):
        return make_env(cfg.track, start, cfg.task_kwargs, cfg.environment_kwargs, seed)

    return env_fn


def env_threads(cfg) -> int:
    """Threads that step the training envs: ``cfg.env_threads``, or with 0 one per CPU core
    the calling thread may use (the vector env caps it at ``num_envs``).

    With ``--pin-learner`` an async learner process has a core of its own and the actor's
    thread the others, so "per core" counts the actor's; with ``--no-pin-learner`` the env
    threads share the learner's core while it waits (``benchmarks/train_speed.py
    --no-pin-learner`` measures it; docs/TRAINING.md, "Throughput")."""
    if cfg.env_threads > 0:
        return int(cfg.env_threads)
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, cores)


def make_train_envs(cfg, env_fn: EnvFn | None = None) -> gymnasium.vector.VectorEnv:
    """The run's training vector env: ``cfg.num_envs`` envs of ``cfg.start``, env ``i``
    seeded ``cfg.seed + i``.

    Args:
        cfg: the run's configuration (track, task and env kwargs, seed, threads).
        env_fn: ``None``: a ``mjdrive.vector.TrackVectorEnv`` of the run's track stepped by
            :func:`env_threads` threads; else a ``SyncVectorEnv`` of ``env_fn``'s envs.

    Returns:
        A ``VectorEnv`` with autoreset mode ``SAME_STEP`` (not reset yet).
    """
    if env_fn is None and cfg.env_id:
        env_fn = gym_env_fn(cfg.env_id, cfg.env_kwargs)
    if env_fn is not None:
        envs = make_vector_env(env_fn, cfg.start, cfg.num_envs, cfg.seed)
        try:
            check_spaces(
                envs.single_observation_space,
                envs.single_action_space,
                cfg.env_id or "from env_fn",
            )
        except ValueError:
            envs.close()
            raise
        return envs
    return _track_vector_env(cfg, cfg.task(), cfg.num_envs, cfg.seed, env_threads(cfg))


def _track_vector_env(
    cfg, task: str, num_envs: int, seed: int, threads: int, pinned: bool = False, **set_kw
):
    """A ``mjdrive.vector.TrackVectorEnv`` of the run's track, task and env kwargs; on
    ``--track procgen`` a ``mjdrive.vector.ProcgenVectorEnv`` of the task kwargs' track set
    (``set_kw`` overriding its options), with car i on track i of the set if ``pinned``."""
    from mjdrive.vector import ProcgenVectorEnv, TrackVectorEnv

    if cfg.track == PROCGEN_TRACK:
        own, kwargs = split_set_options(cfg.task_kwargs)
        own.update(set_kw)
        size = own.get("num_tracks", DEFAULT_NUM_TRACKS)
        return ProcgenVectorEnv(
            num_envs,
            task,
            **own,
            task_kwargs={**kwargs, "random": int(seed)},
            environment_kwargs=dict(cfg.environment_kwargs),
            num_threads=threads,
            track_indices=[i % size for i in range(num_envs)] if pinned else None,
        )
    return TrackVectorEnv(
        num_envs,
        task,
        cfg.track,
        task_kwargs={**cfg.task_kwargs, "random": int(seed)},
        environment_kwargs=dict(cfg.environment_kwargs),
        num_threads=threads,
    )


def make_eval_envs(
    cfg, start: str, num_envs: int, seed: int, env_fn: EnvFn | None = None
) -> gymnasium.vector.VectorEnv:
    """The vector env of one kind of greedy evaluation drive: ``num_envs`` cars of ``start``
    on the run's track, car ``i`` seeded ``seed + i``, stepped together. On ``--track
    procgen`` the fixed-start car i drives training track ``i % num_tracks`` (every track of
    a set of up to ``num_envs``), the dynamic ones draw theirs.

    ``env_fn`` ``None``: a ``mjdrive.vector.TrackVectorEnv`` with one thread (evaluations
    run beside training); else a ``SyncVectorEnv`` of ``env_fn``'s envs.
    """
    if env_fn is None and cfg.env_id:
        env_fn = gym_env_fn(cfg.env_id, cfg.env_kwargs)
    if env_fn is not None:
        return make_vector_env(env_fn, start, num_envs, seed)
    return _track_vector_env(cfg, f"{start}_start", num_envs, seed, 1, pinned=start == "fixed")


def make_test_track_envs(cfg, num_tracks: int, seed: int) -> gymnasium.vector.VectorEnv:
    """The vector env of ``--eval-test-tracks``: car i drives test track i of a procgen run's
    set (the ``"test"`` split, never trained on) from its fixed start, one thread."""
    return _track_vector_env(
        cfg, "fixed_start", num_tracks, seed, 1, pinned=True, split="test", num_tracks=num_tracks
    )


def make_vector_env(
    env_fn: EnvFn, start: str, num_envs: int, seed: int
) -> gymnasium.vector.VectorEnv:
    """A ``SyncVectorEnv`` of ``num_envs`` envs of ``env_fn``, env ``i`` seeded ``seed + i``.

    Args:
        env_fn: builds one env, ``env_fn(start, seed)``.
        start: the training protocol, ``"fixed"`` or ``"dynamic"``.
        num_envs: number of envs.
        seed: seed of env 0.

    Returns:
        A ``VectorEnv`` with autoreset mode ``SAME_STEP`` (not reset yet).
    """
    fns = [lambda i=i: env_fn(start, seed + i) for i in range(num_envs)]
    return gymnasium.vector.SyncVectorEnv(
        fns, autoreset_mode=gymnasium.vector.AutoresetMode.SAME_STEP
    )


def _sub_envs(vec) -> list:
    return list(getattr(vec, "envs", []))


def get_env_rng_states(vec) -> list:
    """Each training env's task random state (``None`` for an env without one), for resume."""
    if hasattr(vec, "get_rng_state"):
        return list(vec.get_rng_state())
    return [e.get_rng_state() if hasattr(e, "get_rng_state") else None for e in _sub_envs(vec)]


def set_env_rng_states(vec, states: list) -> None:
    """Inverse of :func:`get_env_rng_states` (missing or ``None`` entries are skipped)."""
    if hasattr(vec, "set_rng_state"):
        now = vec.get_rng_state()
        vec.set_rng_state(
            [
                st if st is not None else cur
                for st, cur in zip(list(states) + [None] * len(now), now, strict=False)
            ]
        )
        return
    for env, st in zip(_sub_envs(vec), states, strict=False):
        if st is not None and hasattr(env, "set_rng_state"):
            env.set_rng_state(st)
