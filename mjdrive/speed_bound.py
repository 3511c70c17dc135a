"""The fastest a drive along a track's centerline can be, for our car: a speed bound.

The classic forward-backward speed profile (start from rest; never faster than the top speed
or than ``sqrt(a_lat / curvature)``; accelerate and brake at the drive controller's rates in
:mod:`mjdrive.car`) integrated along the centerline. In the core, pure numpy, because the
benchmark's score (:mod:`mjdrive.benchmark`) divides by it; ``python -m
mjdrive.analysis.lap_bound`` prints it per track, also at the limits the car measurably
achieves.
"""

from __future__ import annotations

import numpy as np

from mjdrive.car import ACCELERATION, DECELERATION, LATERAL_ACCELERATION, TOP_SPEED
from mjdrive.centerline import Track, load_track

__all__ = ["speed_profile", "curvature_at", "centerline_curvature", "drive_bound_seconds",
           "min_lap_time"]  # fmt: skip


def speed_profile(
    curvature: np.ndarray,
    ds: float,
    top_speed: float = TOP_SPEED,
    acceleration: float = ACCELERATION,
    deceleration: float = DECELERATION,
    lateral_acceleration: float = LATERAL_ACCELERATION,
) -> np.ndarray:
    """The fastest speed (m/s) at each of the points ``ds`` apart, starting from rest."""
    k = np.abs(np.asarray(curvature, dtype=float))
    if k.ndim != 1 or k.size < 2 or not ds > 0:
        raise ValueError("curvature must be a 1-D array of >= 2 points and ds > 0")
    for name, value in (
        ("top_speed", top_speed),
        ("acceleration", acceleration),
        ("deceleration", deceleration),
        ("lateral_acceleration", lateral_acceleration),
    ):
        if not value > 0:
            raise ValueError(f"{name} must be > 0, got {value!r}")
    with np.errstate(divide="ignore"):
        v = np.minimum(top_speed, np.sqrt(lateral_acceleration / k))
    v[0] = 0.0
    for i in range(1, v.size):  # accelerate
        v[i] = min(v[i], np.sqrt(v[i - 1] ** 2 + 2.0 * acceleration * ds))
    for i in range(v.size - 2, -1, -1):  # brake in time
        v[i] = min(v[i], np.sqrt(v[i + 1] ** 2 + 2.0 * deceleration * ds))
    return v


def curvature_at(track: Track, s: np.ndarray) -> np.ndarray:
    """|curvature| (1/m) of the centerline at arc lengths ``s`` (taken around the loop).

    The centerline is a polyline: corners are arcs of short segments, so curvature lives at
    the vertices. Each vertex gets its turning angle over the mean length of its two segments
    (exact for a uniformly sampled arc), and each point the curvature of the nearest vertex.
    """
    length = track.segment_lengths  # segment i: vertex i -> i + 1 (closed loop)
    d = np.diff(track.closed, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((heading - np.roll(heading, 1) + np.pi) % (2 * np.pi) - np.pi)  # at vertex i
    kappa = turn / (0.5 * (length + np.roll(length, 1)))
    s = np.asarray(s, dtype=float) % track.length
    # fractional vertex index along the loop, rounded: the nearest vertex
    nearest = np.rint(np.interp(s, track.cumulative_s, np.arange(len(track.cumulative_s))))
    return kappa[nearest.astype(int) % len(kappa)]


def centerline_curvature(track: Track, ds: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Arc lengths from the start to the goal, ``ds`` apart, and |curvature| there (1/m)."""
    s = np.arange(0.0, track.goal_s, ds)
    return s, curvature_at(track, s)


def drive_bound_seconds(
    track: Track | str, start_s: float = 0.0, ds: float = 0.25, **limits
) -> float:
    """Seconds of the fastest drive from rest at arc length ``start_s`` to the goal.

    The drive covers what the task counts as the episode's start-to-goal arc,
    ``(goal_s - start_s) mod length`` (a whole lap from the fixed start). ``limits``:
    :func:`speed_profile`'s keyword arguments.
    """
    track = load_track(track)
    span = (track.goal_s - float(start_s)) % track.length or track.length
    s = np.arange(0.0, span, ds)
    v = speed_profile(curvature_at(track, float(start_s) + s), ds, **limits)
    mean = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)
    return float(np.sum(np.diff(s) / mean))


def min_lap_time(track: Track | str, ds: float = 0.25, **limits) -> float:
    """Seconds of the fastest start-to-goal drive along the centerline (see module doc)."""
    return drive_bound_seconds(track, 0.0, ds, **limits)
