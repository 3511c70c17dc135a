"""The shipped track designs, written as turtle drives of straights and arcs.

The CSV centerlines under ``models/tracks/`` are the source of truth the simulator reads;
this module is how they were drawn, so they can be re-drawn and extended:
``python -m mjdrive.track_designs`` rewrites the CSVs (then ``mjdrive-make-track --all``
regenerates the MJCF).
"""

from __future__ import annotations

import argparse

import numpy as np

from mjdrive import assets
from mjdrive.track import Track


class Turtle:
    """Builds a polyline from straight runs and circular arcs (angles in degrees, left +)."""

    def __init__(self, x: float, y: float, heading_deg: float, arc_step_deg: float = 15.0):
        self.points = [(float(x), float(y))]
        self.x, self.y = float(x), float(y)
        self.heading = np.deg2rad(heading_deg)
        self.arc_step = arc_step_deg

    def straight(self, length: float) -> Turtle:
        self.x += length * np.cos(self.heading)
        self.y += length * np.sin(self.heading)
        self.points.append((self.x, self.y))
        return self

    def arc(self, radius: float, angle_deg: float) -> Turtle:
        """Turns by ``angle_deg`` (left positive) on a circle of ``radius``."""
        n = max(1, int(np.ceil(abs(angle_deg) / self.arc_step)))
        sign = np.sign(angle_deg)
        cx = self.x - sign * radius * np.sin(self.heading)
        cy = self.y + sign * radius * np.cos(self.heading)
        start = self.heading - sign * np.pi / 2
        for k in range(1, n + 1):
            a = start + sign * np.deg2rad(abs(angle_deg)) * k / n
            self.points.append((cx + radius * np.cos(a), cy + radius * np.sin(a)))
        self.heading += np.deg2rad(angle_deg)
        self.x, self.y = self.points[-1]
        return self

    def goto_x(self, x: float) -> Turtle:
        """Drives straight (heading along +x or -x) until ``x``."""
        return self.straight(self._ahead(x - self.x, np.cos(self.heading)))

    def goto_y(self, y: float) -> Turtle:
        """Drives straight (heading along +y or -y) until ``y``."""
        return self.straight(self._ahead(y - self.y, np.sin(self.heading)))

    @staticmethod
    def _ahead(delta: float, direction: float) -> float:
        if abs(direction) < 0.999 or delta * direction < -1e-9:
            raise ValueError("the target is not straight ahead of the turtle")
        return abs(delta)

    def array(self) -> np.ndarray:
        return np.asarray(self.points)


#: The paper's map and its fixed start / goal (section 4.3.1), in metres.
PAPER_MAP = (300.0, 200.0)
PAPER_START = (270.0, 200.0)
PAPER_GOAL = (105.0, 200.0)
PAPER_LENGTH = 6845.0

_PITCH = 6.0  # Lane-to-lane spacing of the serpentine: width 4 + 2 walls + 1.6 m gap.
_TOP_Y = 196.0  # The top lane sits 4 m inside the map edge: start and goal are its points.


def paper_points(n_lanes: int = 26, lane_top: float = 177.0) -> np.ndarray:
    """The paper track: an easy perimeter first, then hairpins, chicanes and S-bends.

    The drive starts at the projection of the paper's start (270, 200) onto the top lane,
    (270, 196), heading east; runs the easy perimeter (wide corners, gentle sweeps); then a
    serpentine of ``n_lanes`` hairpin lanes 6 m apart; then a block of lanes 12 m apart with
    chicanes; then returns up the east exit lane and west along an inner channel to the top
    lane, where the goal (105, 196) lies 165 m before the start.
    """
    t = Turtle(PAPER_START[0], _TOP_Y, 0.0)
    # --- easy part: wide corners (r = 12 m) and gentle sweeps (r = 40 m) around the map.
    t.goto_x(282.0).arc(12, -90)  # east side, heading south at x = 294
    t.goto_y(18.0).arc(12, -90)  # bottom, heading west at y = 6
    t.straight(20)
    for _ in range(3):
        _sweep(t, 40, 18, -1)
        t.straight(22)
    t.goto_x(18.0).arc(12, -90)  # west side, heading north at x = 6
    t.goto_y(lane_top)
    # --- hard part 1: serpentine of tight hairpins (r = 3 m), lanes 6 m apart.
    y_bot = 21.0
    for i in range(n_lanes):
        t.arc(_PITCH / 2, -180 if i % 2 == 0 else 180)
        t.goto_y(y_bot if i % 2 == 0 else lane_top)
    if n_lanes % 2:
        raise ValueError("n_lanes must be even so the serpentine ends heading north")
    # --- hard part 2: lanes 12 m apart, east/west, from the top down, with chicanes.
    x_left, x_right = t.x + 12.0, 270.0
    t.arc(_PITCH / 2, -90)  # heading east at y = lane_top + 3
    t.goto_x(x_right)
    n_chicane_lanes = int((t.y - 36.0) // 12.0)
    for k in range(n_chicane_lanes):
        t.arc(6, -180 if k % 2 == 0 else 180)
        _chicane_run(t, abs((x_left if k % 2 == 0 else x_right) - t.x))
    if n_chicane_lanes % 2:
        raise ValueError("the chicane block must end heading east")
    # --- return: east exit lane (x = 288) north, then west along the channel (y = 186).
    t.goto_x(x_right + 6.0).arc(12, 90)
    t.goto_y(_TOP_Y - 15.0).arc(5, 90)
    t.goto_x(95.0).arc(5, -90).arc(5, -90)  # back on the top lane, heading east
    pts = t.array()
    return pts[:-1] if np.linalg.norm(pts[-1] - pts[0]) < 1e-6 else pts


def _sweep(t: Turtle, radius: float, angle: float, first: int) -> None:
    """A gentle S: out by ``angle`` degrees and back, on arcs of ``radius``."""
    t.arc(radius, first * angle).arc(radius, -2 * first * angle).arc(radius, first * angle)


def _chicane_run(t: Turtle, span: float) -> None:
    """A straight lane of length ``span`` with two chicanes (2.1 m jogs on r = 8 m arcs)."""
    jog = 8 * np.sin(np.deg2rad(30)) * 2  # along-track length of one S of two 30-degree arcs
    rest = span - 4 * jog
    t.straight(rest * 0.2)
    t.arc(8, 30).arc(8, -30)
    t.straight(rest * 0.3)
    t.arc(8, -30).arc(8, 30)
    t.straight(rest * 0.1)
    t.arc(8, -30).arc(8, 30)
    t.straight(rest * 0.2)
    t.arc(8, 30).arc(8, -30)
    t.straight(rest * 0.2)


def oval_points() -> np.ndarray:
    """A short, easy stadium loop (~174 m) for tests and quick training runs."""
    t = Turtle(0.0, 0.0, 0.0)
    t.straight(40).arc(15, 180).straight(40).arc(15, 180)
    return t.array()[:-1]


def designs() -> dict[str, Track]:
    """Every shipped track design, by name."""
    return {
        "paper": Track.from_points(
            paper_points(), 4.0, name="paper", start_xy=(PAPER_START[0], _TOP_Y),
            goal_xy=(PAPER_GOAL[0], _TOP_Y),
        ),
        "oval": Track.from_points(oval_points(), 4.0, name="oval", checkpoint_spacing=10.0),
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="Rewrite the shipped centerline CSVs.")
    parser.add_argument("names", nargs="*", help="designs to write (default: all)")
    args = parser.parse_args(argv)
    for name, track in designs().items():
        if args.names and name not in args.names:
            continue
        path = assets.tracks_dir() / f"{name}.csv"
        track.save_csv(path)
        print(f"wrote {path}: loop {track.length:.1f} m, start to goal {track.goal_s:.1f} m")


if __name__ == "__main__":
    main()
