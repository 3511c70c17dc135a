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
from mjdrive.centerline import Track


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
            paper_points(),
            4.0,
            name="paper",
            start_xy=(PAPER_START[0], _TOP_Y),
            goal_xy=(PAPER_GOAL[0], _TOP_Y),
        ),
        "oval": Track.from_points(oval_points(), 4.0, name="oval", checkpoint_spacing=10.0),
        "paper_mirror": Track.from_points(
            paper_mirror_points(),
            4.0,
            name="paper_mirror",
            start_xy=(PAPER_MAP[0] - PAPER_START[0], _TOP_Y),
            goal_xy=(PAPER_MAP[0] - PAPER_GOAL[0], _TOP_Y),
        ),
        "spiral": Track.from_points(spiral_points(), 4.0, name="spiral"),
        "technical": Track.from_points(technical_points(), 4.0, name="technical"),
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


# ---------------------------------------------------------------------- generalisation tracks
# Held-out layouts for the generalisation study (docs/TRACKS.md). Each is drawn with the same
# turtle; all keep the 4 m corridor, lanes >= 6 m apart and turns of radius >= 3 m.


def paper_mirror_points() -> np.ndarray:
    """The paper track mirrored left-right (x -> 300 - x), driven in the same order.

    Every left turn of the paper track becomes a right turn and vice versa; lengths, radii and
    the easy-then-hard order are unchanged. The fixed start is the mirror of the paper's,
    (30, 196) heading west, and the goal the mirror of its goal, (195, 196).
    """
    pts = paper_points().copy()
    pts[:, 0] = PAPER_MAP[0] - pts[:, 0]
    return pts


def spiral_points(n_rings: int = 8, outer_radius: float = 45.0) -> np.ndarray:
    """A double rectangular spiral: wind in clockwise, hairpin, wind out anticlockwise.

    Rings ``k = 0 .. n_rings - 1`` are rounded rectangles inset ``4 + 6 k`` m from the map
    edge with concentric corners of radius ``outer_radius - 6 k`` (45 m outside, 3 m at the
    innermost ring), so the turns tighten as the car spirals in. The inward arm uses the
    even rings, the outward arm the odd rings in between (the lane next to the car always
    runs the other way). On the west side every lane shifts two rings in one S-bend (35
    degrees, r = 33 m); 180-degree r = 3 m hairpins join the arms at the centre and at the
    outside. Every ring's straights carry 2.1 m chicanes, at the same places on every ring.
    The fixed start is the outer hairpin's exit, (4, 118.06) heading north; the goal is one lap.
    """
    if n_rings % 2 or n_rings < 4:
        raise ValueError("n_rings must be an even number >= 4")
    if outer_radius - _PITCH * (n_rings - 1) < 3.0:
        raise ValueError("the innermost ring's corners would be tighter than 3 m")
    w, h = PAPER_MAP
    theta = 35.0
    r_shift = 2 * _PITCH / (2 * (1 - np.cos(np.deg2rad(theta))))  # two rings of lateral shift
    y_zone = 70.0  # the shift S-bends start here on the west side (northbound)
    y_zone_top = y_zone + 2 * r_shift * np.sin(np.deg2rad(theta))
    y_inner_hairpin, y_outer_hairpin = y_zone - 10.0, y_zone_top + 10.0
    # Chicanes: intervals (along the side) where every lane is offset 2.1 m toward the centre.
    north_south = [(70.0, 100.0), (140.0, 165.0), (205.0, 235.0)]
    east_west = [(60.0, 85.0), (115.0, 140.0)]

    def inset(k):
        return 4.0 + _PITCH * k, outer_radius - _PITCH * k

    t = Turtle(4.0, y_outer_hairpin, 90.0)
    # Inward arm, clockwise: west side north, north side east, east side south, south west.
    for k in range(0, n_rings, 2):
        d, r = inset(k)
        t.goto_y(h - d - r).arc(r, -90)
        _chicane_side(t, w - d - r, north_south, "x", toward_centre=-1)
        t.arc(r, -90)
        _chicane_side(t, d + r, east_west, "y", toward_centre=-1)
        t.arc(r, -90)
        _chicane_side(t, d + r, north_south, "x", toward_centre=-1)
        t.arc(r, -90)
        if k + 2 < n_rings:
            t.goto_y(y_zone).arc(r_shift, -theta).arc(r_shift, theta)
        else:
            t.goto_y(y_inner_hairpin).arc(_PITCH / 2, -180)
    # Outward arm, anticlockwise: west side south, south side east, east side north, north west.
    for k in range(n_rings - 1, 0, -2):
        d, r = inset(k)
        t.goto_y(d + r).arc(r, 90)
        _chicane_side(t, w - d - r, north_south, "x", toward_centre=+1)
        t.arc(r, 90)
        _chicane_side(t, h - d - r, east_west, "y", toward_centre=+1)
        t.arc(r, 90)
        _chicane_side(t, d + r, north_south, "x", toward_centre=+1)
        t.arc(r, 90)
        if k - 2 > 0:
            t.goto_y(y_zone_top).arc(r_shift, -theta).arc(r_shift, theta)
        else:
            t.goto_y(y_outer_hairpin).arc(_PITCH / 2, -180)
    pts = t.array()
    if np.linalg.norm(pts[-1] - pts[0]) > 1e-6:
        raise AssertionError(f"spiral does not close: {pts[-1]} != {pts[0]}")
    return pts[:-1]


def _chicane_side(t: Turtle, target: float, intervals, axis: str, toward_centre: int) -> None:
    """Drives straight along ``axis`` to ``target``, jogging 2.1 m aside over ``intervals``.

    The offset is geometric (the same whichever way the side is driven) so parallel lanes
    that share the intervals stay 6 cos(30 deg) = 5.2 m apart. ``toward_centre`` is the sign
    of the turn (left +) that moves a lane toward the map centre on the current heading.
    """
    i = 0 if axis == "x" else 1
    pos = (t.x, t.y)[i]
    forward = 1.0 if target > pos else -1.0
    jog_len = 2 * 8 * np.sin(np.deg2rad(30))
    edges = sorted((a if forward > 0 else b, b if forward > 0 else a) for a, b in intervals)
    if forward < 0:
        edges = edges[::-1]
    for enter, leave in edges:
        # Enter the offset: the ramp lies on [enter, enter + jog] in driving order.
        _straight_to(t, i, enter)
        t.arc(8, toward_centre * 30).arc(8, -toward_centre * 30)
        _straight_to(t, i, leave - forward * jog_len)
        t.arc(8, -toward_centre * 30).arc(8, toward_centre * 30)
    _straight_to(t, i, target)


def _straight_to(t: Turtle, axis: int, value: float) -> None:
    delta = value - (t.x, t.y)[axis]
    direction = (np.cos(t.heading), np.sin(t.heading))[axis]
    if delta * direction < -1e-6:
        raise ValueError("the target is behind the turtle")
    if abs(delta) > 1e-9:
        t.straight(abs(delta) / abs(direction))


def technical_points() -> np.ndarray:
    """A short technical loop (~1.5 km): chicanes, a ten-lane r = 3 m hairpin serpentine,
    a staircase of 90-degree r = 3 m corners and S-bends, in the map's south-west.

    The fixed start is (50, 10) heading east; the goal is one lap.
    """
    t = Turtle(50.0, 10.0, 0.0)
    # Bottom straight with three chicanes (tight: r = 6 m, 30 degrees).
    for _ in range(3):
        t.straight(18).arc(6, 30).arc(6, -30).straight(6).arc(6, -30).arc(6, 30)
    t.goto_x(195.0).arc(6, 90)  # heading north at x = 201
    # East side: S-bends (r = 5 m, 60 degrees) on the way north.
    t.straight(10).arc(5, 60).arc(5, -60).straight(8).arc(5, -60).arc(5, 60)
    t.goto_y(95.0).arc(3, 90)  # heading west at y = 98
    t.goto_x(180.0).arc(3, 90)  # heading south: the serpentine, lanes 6 m apart
    for i in range(10):
        t.goto_y(30.0 if i % 2 == 0 else 95.0)
        if i < 9:
            t.arc(3, -180 if i % 2 == 0 else 180)
    t.arc(3, 90)  # heading west at y = 98
    t.straight(8).arc(6, 30).arc(6, -30).straight(4).arc(6, -30).arc(6, 30)
    t.goto_x(90.0)
    # Staircase down to the south-west: alternating 90-degree r = 3 m corners.
    for _ in range(3):
        t.arc(3, 90).straight(9).arc(3, -90).straight(9)
    t.arc(5, 90)  # heading south
    t.goto_y(15.0).arc(5, 90)  # heading east at y = 10
    t.goto_x(50.0)
    pts = t.array()
    if np.linalg.norm(pts[-1] - pts[0]) > 1e-6:
        raise AssertionError(f"technical does not close: {pts[-1]} != {pts[0]}")
    return pts[:-1]


if __name__ == "__main__":
    main()
