"""The Gymnasium env on procedural tracks: ``gymnasium.make("mjdrive/TrackProcgen-v1",
num_tracks=10)``.

Every reset draws one of the ``num_tracks`` tracks of ``split`` (the ``procgen`` suite
domain, :mod:`mjdrive.suite.procgen`) and ``info`` names it: ``track_index`` (its index in
the split) and ``track_seed`` (its generator seed, :func:`mjdrive.procedural.generate_track`).
Training on N tracks and testing on unseen ones (Procgen's ``num_levels``): make the train
env with ``num_tracks=N`` and the test env with ``split="test"``. The ids
(``mjdrive.gym_env.PROCGEN_ENV_IDS``, ``PROCGEN_CONTINUOUS_ENV_IDS``) are registered with the
others by ``mjdrive.gym_env.register_envs``.
"""

from __future__ import annotations

import gymnasium

from mjdrive import checks, procedural
from mjdrive.gym_env import TrackEnv, check_render_options, check_rng_state
from mjdrive.procedural_set import DEFAULT_NUM_TRACKS
from mjdrive.suite.procgen import TRACK_SET_OPTIONS
from mjdrive.suite.track_set import DEFAULT_CACHE_SIZE
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = ["PROCGEN_TRACK", "SET_OPTIONS", "ProcgenTrackEnv", "split_set_options"]

#: The ``track`` a caller names to train or evaluate on procedural tracks
#: (``mjdrive-train --track procgen``, :func:`mjdrive.evaluation.make_env`): the set is then
#: chosen by :data:`SET_OPTIONS` among the task kwargs.
PROCGEN_TRACK = "procgen"
#: The kwargs that choose the track set and its cache (the rest are the ``track`` task's).
SET_OPTIONS = (*TRACK_SET_OPTIONS, "cache_size")


def split_set_options(task_kwargs: dict | None) -> tuple[dict, dict]:
    """``task_kwargs`` as ``(the set's options, the task's options)``: what
    :class:`ProcgenTrackEnv` takes as its own arguments, and its ``task_kwargs``.

    Raises:
        ValueError: ``task_kwargs`` is not a dict.
    """
    kwargs = checks.mapping("task_kwargs", task_kwargs)
    own = {k: kwargs.pop(k) for k in SET_OPTIONS if k in kwargs}
    return own, kwargs


class ProcgenTrackEnv(TrackEnv):
    """A ``track`` task on procedural tracks, one drawn from a set at every reset.

    Args:
        task: ``"fixed_start"`` or ``"dynamic_start"`` (the start protocol on each track).
        num_tracks: Tracks in the set (>= 1): tracks ``0 .. num_tracks - 1`` of ``split``.
        split: ``"train"`` or ``"test"``: disjoint generator seeds (``mjdrive.seeds``), so a
            test track is never a training track.
        difficulty: 0 (easy) .. 1 (hard), or ``"easy"`` / ``"medium"`` / ``"hard"``.
        track_length: Loop length of each track (m).
        track_width: Corridor width (m).
        cache_size: Track envs kept built (each about 12 MB for a 1.5 km track); a track
            drawn again after it was evicted is built again (~0.2 s). Pass
            ``cache_size=num_tracks`` to build each track once.
        task_kwargs, environment_kwargs, render_mode, camera, width, height, continuous:
            As :class:`mjdrive.gym_env.TrackEnv`'s (``task_kwargs`` apply on every track;
            ``width`` / ``height`` are the frame's pixels).

    ``reset(seed=s)`` seeds the draws of the track and of its start; ``reset(options=
    {"track_index": i})`` drives track ``i`` of the set instead of a drawn one (the draw is
    still made, so later episodes do not change). ``info`` (reset and every step) carries
    ``track_index`` and ``track_seed`` besides the task's keys.

    Version history:
        * v1: new in 0.2.0: the task of the ``-v1`` ids on the generator of 0.2.0.
    """

    def __init__(
        self,
        task: str = "fixed_start",
        num_tracks: int = DEFAULT_NUM_TRACKS,
        split: str = "train",
        difficulty=procedural.DEFAULT_DIFFICULTY,
        track_length: float = procedural.DEFAULT_LENGTH,
        track_width: float = DEFAULT_WIDTH,
        cache_size: int = DEFAULT_CACHE_SIZE,
        task_kwargs: dict | None = None,
        environment_kwargs: dict | None = None,
        render_mode: str | None = None,
        camera: str = "chase",
        width: int = 320,
        height: int = 240,
        continuous: bool = False,
    ):
        width, height = check_render_options(render_mode, camera, width, height)
        kwargs = checks.mapping("task_kwargs", task_kwargs)
        for name in (*TRACK_SET_OPTIONS, "cache_size"):
            if name in kwargs:
                raise ValueError(
                    f"task_kwargs[{name!r}]: pass {name} to gymnasium.make itself, not in "
                    "task_kwargs"
                )
        kwargs.update(
            num_tracks=num_tracks,
            split=split,
            difficulty=difficulty,
            track_length=track_length,
            track_width=track_width,
            cache_size=cache_size,
        )
        self._load("procgen", task, kwargs, environment_kwargs, continuous)
        self.render_mode = render_mode
        self.camera, self.width, self.height = camera, width, height

    @property
    def tracks(self):
        """The :class:`mjdrive.procedural_set.TrackSet` the episodes draw from."""
        return self._env.tracks

    def track_id(self) -> dict[str, int]:
        """The current episode's ``track_index`` and ``track_seed``."""
        return {"track_index": self._env.track_index, "track_seed": self._env.track_seed}

    def get_rng_state(self) -> dict:
        """The random state of the track and start draws, for resume."""
        return {"random": self._env.random.get_state(), "episodes": None}

    def set_rng_state(self, state: dict) -> None:
        """Restores :meth:`get_rng_state`.

        Raises:
            ValueError: ``state`` is not a :meth:`get_rng_state` dict (nothing is restored).
        """
        check_rng_state(state, "the env's state")
        self._env.random.set_state(state["random"])

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        gymnasium.Env.reset(self, seed=seed)
        if seed is not None:
            self._env.random.seed(seed)
        ts = self._env.reset(track_index(options))
        self._episode_over = False
        info = dict(self._env.task.diagnostics)
        info.update(self.track_id())
        return ts.observation["state"], info

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        info["track_index"] = self._env.track_index
        info["track_seed"] = self._env.track_seed
        return obs, reward, terminated, truncated, info


def track_index(options: dict | None) -> int | None:
    """``reset``'s ``options["track_index"]`` (``None``: draw the track).

    Raises:
        ValueError: ``options`` is not a dict, or has keys other than ``track_index``.
    """
    if options is None:
        return None
    if not isinstance(options, dict) or set(options) - {"track_index"}:
        raise ValueError(
            "reset options of a procgen env take only 'track_index' (a track of the set), "
            f"got {options!r}"
        )
    return options.get("track_index")
