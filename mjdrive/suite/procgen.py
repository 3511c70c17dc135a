"""The ``procgen`` domain: the ``track`` tasks on procedural tracks, one drawn per episode.

``mjdrive.suite.load("procgen", "dynamic_start", task_kwargs={"num_tracks": 10})``: every
episode draws one of the ``num_tracks`` tracks of ``split`` (docs/TRACKS.md, *Procedural
tracks*) and runs the ``track`` domain's task of the same name on it
(:class:`mjdrive.suite.track_set.TrackSetEnvironment`). Tasks: ``fixed_start``,
``dynamic_start``, ``continuous_fixed_start``, ``continuous_dynamic_start``. Every other
task option (rewards, jitter, ``time_limit``, ``control_timestep``, domain randomisation,
``environment_kwargs``) is the ``track`` task's and applies on every track; the default
time limit is each track's own, start to goal at :data:`MIN_AVERAGE_SPEED` (2 m/s, half the
``track`` task's 4 m/s).
"""

from __future__ import annotations

from dm_control.utils import containers

from mjdrive import checks, procedural
from mjdrive.procedural_set import DEFAULT_NUM_TRACKS, TrackSet
from mjdrive.suite import track as track_domain
from mjdrive.suite.track_set import DEFAULT_CACHE_SIZE, TrackSetEnvironment
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = [
    "SUITE",
    "MIN_AVERAGE_SPEED",
    "TRACK_SET_OPTIONS",
    "continuous_dynamic_start",
    "continuous_fixed_start",
    "dynamic_start",
    "fixed_start",
    "time_limit",
]

SUITE = containers.TaggedTasks()

#: Average speed (m/s) from start to goal that the default time limit allows: half the
#: ``track`` task's 4 m/s, as a hard track has a corner every ~33 m (the scripted driver
#: averages ~3.5 m/s there; docs/TRACKS.md).
MIN_AVERAGE_SPEED = 2.0


def time_limit(track) -> float:
    """The default time limit (sim seconds) of an episode on ``track``."""
    return max(60.0, track.goal_s / MIN_AVERAGE_SPEED)


#: The options that choose the tracks (the rest are the ``track`` task's).
TRACK_SET_OPTIONS = ("num_tracks", "split", "difficulty", "track_length", "track_width")


def _make(
    factory, num_tracks, split, difficulty, track_length, track_width, cache_size, random,
    task_kwargs,
):  # fmt: skip
    """The :class:`TrackSetEnvironment` of ``factory`` (a ``track`` task) on the set."""
    if "track" in task_kwargs:
        raise ValueError(
            "procgen tasks generate their tracks: drop track=... and choose them with "
            f"{', '.join(TRACK_SET_OPTIONS)} (docs/TRACKS.md)"
        )
    if task_kwargs.get("start_period", 1) != 1:
        raise ValueError(
            f"start_period={task_kwargs['start_period']!r}: procgen tasks draw a new start "
            "(and track) every episode; use start_period=1 or leave it out"
        )
    limits = (
        ("track_length", track_length, procedural.MIN_LENGTH, procedural.MAX_LENGTH),
        ("track_width", track_width, procedural.MIN_WIDTH, procedural.MAX_WIDTH),
    )
    for name, value, low, high in limits:  # named as the caller names them
        if not low <= checks.real(f"{name} (m)", value, positive=True) <= high:
            raise ValueError(f"{name} must be in [{low:g}, {high:g}] m, got {value!r}")
    tracks = TrackSet(split, num_tracks, track_length, track_width, difficulty)
    kwargs = dict(task_kwargs)
    limit = kwargs.pop("time_limit", None)
    environment_kwargs = kwargs.get("environment_kwargs")
    if limit is None and isinstance(environment_kwargs, dict):
        limit = environment_kwargs.get("time_limit")  # the track task reads it there

    def make_env(track):
        own = time_limit(track) if limit is None else limit
        return factory(track=track, time_limit=own, **kwargs)

    return TrackSetEnvironment(tracks, make_env, random=random, cache_size=cache_size)


def _task(factory, name: str, summary: str, *tags: str):
    """The procgen task ``name``: ``factory`` (a ``track`` task) on a drawn track, added
    to :data:`SUITE` with ``tags``. One signature and docstring for all four tasks."""

    def task(
        num_tracks=DEFAULT_NUM_TRACKS,
        split="train",
        difficulty=procedural.DEFAULT_DIFFICULTY,
        track_length=procedural.DEFAULT_LENGTH,
        track_width=DEFAULT_WIDTH,
        cache_size=DEFAULT_CACHE_SIZE,
        random=None,
        **task_kwargs,
    ):
        return _make(
            factory, num_tracks, split, difficulty, track_length, track_width, cache_size,
            random, task_kwargs,
        )  # fmt: skip

    task.__name__ = task.__qualname__ = name
    task.__doc__ = f"""{summary}

    Args:
        num_tracks: Tracks in the set (>= 1): tracks 0 .. num_tracks - 1 of the split.
        split: ``"train"`` or ``"test"`` (disjoint generator seeds).
        difficulty: 0 (easy) .. 1 (hard), or ``"easy"`` / ``"medium"`` / ``"hard"``.
        track_length: Loop length of each track (m).
        track_width: Corridor width (m).
        cache_size: Track envs kept built (``TrackSetEnvironment``).
        random: Seed or ``np.random.RandomState`` of the track (and start) draws.
        **task_kwargs: The ``track`` task's options, applied on every track.
    """
    return SUITE.add("procgen", *tags)(task)


fixed_start = _task(
    track_domain.fixed_start, "fixed_start", "Each episode from the fixed start of a drawn track."
)
dynamic_start = _task(
    track_domain.dynamic_start,
    "dynamic_start",
    "Each episode from a start drawn along a drawn track.",
)
continuous_fixed_start = _task(
    track_domain.continuous_fixed_start,
    "continuous_fixed_start",
    "``fixed_start`` with the continuous action ``(speed, steer)`` in [-1, 1]^2.",
    "continuous",
)
continuous_dynamic_start = _task(
    track_domain.continuous_dynamic_start,
    "continuous_dynamic_start",
    "``dynamic_start`` with the continuous action ``(speed, steer)`` in [-1, 1]^2.",
    "continuous",
)
