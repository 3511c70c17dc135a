"""A lower bound on a track's lap time for our car: the fastest speed profile on the centerline.

The paper reports lap times (11.0 min at the first traversal, 6.2 min after fine-tuning) but
not its track's corners, so "is our track as hard as theirs?" needs a number that depends only
on geometry and the car's limits. This is it: the classic forward-backward speed profile
(start from rest; never faster than the top speed or than ``sqrt(a_lat / curvature)``;
accelerate and brake at the drive controller's rates, or with ``--measured`` at the rates the
car achieves, ``mjdrive.analysis.car_limits``), integrated along the centerline from the start to
goal. A policy following the centerline cannot be faster; cutting corners
inside a 4 m corridor gains little.

    python -m mjdrive.analysis.lap_bound --all
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from mjdrive.assets import track_names
from mjdrive.car import ACCELERATION, DECELERATION, LATERAL_ACCELERATION, TOP_SPEED
from mjdrive.centerline import Track, load_track

__all__ = ["speed_profile", "centerline_curvature", "min_lap_time", "main"]

#: The car's limits are the drive controller's (mjdrive.suite.track); the top speed is what
#: the fastest action asks for (the wheels' 100 rad/s x 0.2 m).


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


def centerline_curvature(track: Track, ds: float = 0.25):
    """Arc lengths from the start to the goal and |curvature| there (1/m).

    The centerline is a polyline: corners are arcs of short segments, so curvature lives at
    the vertices. Each vertex gets its turning angle over the mean length of its two segments
    (exact for a uniformly sampled arc), and each point of the centerline the curvature of
    the nearest vertex.
    """
    length = track.segment_lengths  # segment i: vertex i -> i + 1 (closed loop)
    d = np.diff(track.closed, axis=0)
    heading = np.arctan2(d[:, 1], d[:, 0])
    turn = np.abs((heading - np.roll(heading, 1) + np.pi) % (2 * np.pi) - np.pi)  # at vertex i
    kappa = turn / (0.5 * (length + np.roll(length, 1)))
    s = np.arange(0.0, track.goal_s, ds)
    # fractional vertex index along the loop, rounded: the nearest vertex
    nearest = np.rint(np.interp(s, track.cumulative_s, np.arange(len(track.cumulative_s))))
    return s, kappa[nearest.astype(int) % len(kappa)]


def min_lap_time(track: Track | str, ds: float = 0.25, **limits) -> float:
    """Seconds of the fastest start-to-goal drive along the centerline (see module doc)."""
    track = load_track(track)
    s, k = centerline_curvature(track, ds)
    v = speed_profile(k, ds, **limits)
    mean = np.maximum(0.5 * (v[1:] + v[:-1]), 1e-6)
    return float(np.sum(np.diff(s) / mean))


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("tracks", nargs="*", help="track names or centerline CSVs")
    p.add_argument("--all", action="store_true", help="every shipped track")
    p.add_argument(
        "--measured",
        action="store_true",
        help="use the limits the car achieves (python -m mjdrive.analysis.car_limits) "
        "instead of those the drive controller asks for",
    )
    a = p.parse_args(argv)
    names = list(track_names()) if a.all else a.tracks
    if not names:
        p.error("name a track (e.g. paper) or pass --all")
    limits = {
        "acceleration": ACCELERATION,
        "deceleration": DECELERATION,
        "lateral_acceleration": LATERAL_ACCELERATION,
    }
    source = "the drive controller's limits"
    if a.measured:
        from mjdrive.analysis.car_limits import measure

        lim = measure()
        limits = {
            "acceleration": lim.acceleration,
            "deceleration": lim.deceleration,
            "lateral_acceleration": lim.lateral_acceleration,
        }
        source = "limits measured by mjdrive.analysis.car_limits"
    print(
        f"car, {source}: top speed {TOP_SPEED:g} m/s, acceleration "
        f"{limits['acceleration']:.3g}, braking {limits['deceleration']:.3g}, lateral "
        f"{limits['lateral_acceleration']:.3g} m/s^2"
    )
    print("track            start-to-goal (m)   fastest lap (min)   mean speed (m/s)")
    for name in names:
        try:
            track = load_track(name)
        except (ValueError, OSError) as exc:  # TrackError is a ValueError
            print(f"lap_bound: error: {exc}", file=sys.stderr)
            return 2
        t = min_lap_time(track, **limits)
        print(f"{track.name:<16} {track.goal_s:>17.0f} {t / 60:>19.2f} {track.goal_s / t:>18.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
