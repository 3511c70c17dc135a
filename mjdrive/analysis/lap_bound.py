"""A lower bound on a track's lap time for our car: the fastest speed profile on the centerline.

The bound itself is :mod:`mjdrive.speed_bound` (core). The paper reports lap times (11.0 min
at the first traversal, 6.2 min after fine-tuning) but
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

from mjdrive.assets import track_names
from mjdrive.car import ACCELERATION, DECELERATION, LATERAL_ACCELERATION, TOP_SPEED
from mjdrive.centerline import load_track
from mjdrive.speed_bound import min_lap_time

__all__ = ["main"]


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
