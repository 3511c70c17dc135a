"""Procedural tracks: a closed, walled corridor from a seed and three parameters (issue #37).

``generate_track(seed, length=1500, width=4, difficulty=0.5)`` returns a
:class:`~mjdrive.centerline.Track`, built by ``Track.from_points`` like the shipped designs
(so the same centerline -> MJCF path, and the same checks, ``Track.check_drivable``).

How a track is made: a random simple loop of cells on a square grid of pitch ``P`` (twice
the corner radius), grown from a small rectangle by *bumps* (a stretch of the loop pushed
out or in by ``k`` cells, one cell wide or wider) until it is ``length`` m long. A straight
cell is drawn as a straight, a corner cell as a quarter circle of radius ``P / 2`` about the
cell corner; two corners in a row that turn the same way make a hairpin (a U-turn of radius
``P / 2``, the paper's serpentine when ``P`` = 6 m). Lanes in neighbouring cells are ``P``
apart and never closer, so with ``P >= width + 2 x wall thickness + 1.6 m`` (the paper's
gap) the corridor cannot overlap itself: valid by construction, and checked anyway. Long
straights get chicanes (an S out and an S back on arcs of :attr:`Settings.chicane_radius`)
on the side where the neighbouring cells are free. The fixed start is the entry of the
longest straight; the goal is one full lap.

Only a ``numpy.random.Generator`` seeded with ``seed`` draws, so the same seed and parameters
give the same track on any machine (``tests/test_procedural.py`` compares a golden hash of
the rounded points; NumPy keeps ``Generator.integers`` / ``random`` streams stable across its
releases in practice, not by promise, and that test is what would notice).
"""

from __future__ import annotations

import dataclasses
import math
import numbers

import numpy as np

from mjdrive.centerline import Track
from mjdrive.track_designs import Turtle
from mjdrive.track_validation import DEFAULT_WALL_THICKNESS, DEFAULT_WIDTH

__all__ = [
    "DEFAULT_DIFFICULTY",
    "DEFAULT_LENGTH",
    "DIFFICULTIES",
    "MAX_LENGTH",
    "MIN_LENGTH",
    "Settings",
    "difficulty_value",
    "generate_track",
    "settings",
]

#: Named difficulties (any float in [0, 1] works too).
DIFFICULTIES = {"easy": 0.0, "medium": 0.5, "hard": 1.0}
DEFAULT_LENGTH = 1500.0
DEFAULT_DIFFICULTY = 0.5
#: Loop lengths :func:`generate_track` accepts (m).
MIN_LENGTH, MAX_LENGTH = 300.0, 20_000.0
#: Corridor widths it accepts (m): the car is 0.8 m wide and the dynamic start jitters it
#: +/- 0.5 m sideways.
MIN_WIDTH, MAX_WIDTH = 3.0, 12.0
#: Free space between the walls of neighbouring lanes (m): the paper's serpentine has 6 m
#: between lane centres, a 4 m corridor and two 0.2 m walls.
LANE_GAP = 1.6
#: The angle of each arc of a chicane's S-bends (degrees), as the shipped tracks' chicanes.
CHICANE_ANGLE = 30.0
#: Polyline step on arcs (degrees), as ``mjdrive.track_designs.Turtle``'s.
ARC_STEP = 15.0
#: Share of the bounding box the loop's cells fill when it reaches its length.
_FILL = 0.45
#: Failed bump draws after which the box grows by a cell on every side.
_PATIENCE = 2000
_DIRECTIONS = ((1, 0), (0, 1), (-1, 0), (0, -1))


@dataclasses.dataclass(frozen=True)
class Settings:
    """What a difficulty sets (docs/TRACKS.md, *Procedural tracks*).

    Attributes:
        corner_radius: Radius of every 90-degree corner and hairpin (m); the grid pitch is
            twice it. Easy 12 m, hard 3 m (the paper's hairpins), never under
            ``(width + 2 x 0.2 + 1.6) / 2``.
        hairpin_share: Share of the bumps that are one cell wide, whose tip is a hairpin
            (wider bumps end in two corners with a straight between them).
        chicane_share: Share of the straights long enough for one that get a chicane.
        chicane_radius: Radius of the chicanes' four 30-degree arcs (m): a jog of
            ``0.27 x`` it sideways.
        max_lane: Deepest bump (m): the longest lane a bump adds.
    """

    corner_radius: float
    hairpin_share: float
    chicane_share: float
    chicane_radius: float
    max_lane: float

    @property
    def pitch(self) -> float:
        return 2.0 * self.corner_radius


def difficulty_value(difficulty) -> float:
    """``difficulty`` (a name of :data:`DIFFICULTIES` or a number in [0, 1]) as a float.

    Raises:
        ValueError: anything else, naming the choices.
    """
    if isinstance(difficulty, str) and difficulty in DIFFICULTIES:
        return DIFFICULTIES[difficulty]
    ok = isinstance(difficulty, numbers.Real) and not isinstance(difficulty, (bool, np.bool_))
    if ok and math.isfinite(float(difficulty)) and 0.0 <= float(difficulty) <= 1.0:
        return float(difficulty)
    raise ValueError(
        f"difficulty must be a number in [0, 1] or one of {sorted(DIFFICULTIES)}, "
        f"got {difficulty!r}"
    )


def _checked_width(width) -> float:
    ok = isinstance(width, numbers.Real) and not isinstance(width, (bool, np.bool_))
    if not (ok and MIN_WIDTH <= float(width) <= MAX_WIDTH):
        raise ValueError(
            f"width must be a corridor width in metres in [{MIN_WIDTH:g}, {MAX_WIDTH:g}], "
            f"got {width!r}"
        )
    return float(width)


def settings(difficulty=DEFAULT_DIFFICULTY, width: float = DEFAULT_WIDTH) -> Settings:
    """The generator's :class:`Settings` at ``difficulty`` (0 easy .. 1 hard) for a corridor
    of ``width`` m: each a straight line between its easy and its hard value."""
    d = difficulty_value(difficulty)
    width = _checked_width(width)
    floor = (width + 2 * DEFAULT_WALL_THICKNESS + LANE_GAP) / 2
    return Settings(
        corner_radius=max(12.0 - 9.0 * d, floor),
        hairpin_share=0.1 + 0.8 * d,
        chicane_share=0.6 * d,
        chicane_radius=max(12.0 - 6.0 * d, width / 2 + 1.0),
        max_lane=72.0,
    )


def generate_track(
    seed: int,
    *,
    length: float = DEFAULT_LENGTH,
    width: float = DEFAULT_WIDTH,
    difficulty=DEFAULT_DIFFICULTY,
    name: str | None = None,
) -> Track:
    """A procedural track: the same ``seed`` and parameters give the same track.

    Args:
        seed: Any int >= 0 (``mjdrive.procedural_set`` maps the train and test splits to
            disjoint seed ranges).
        length: Loop length to reach (m, in [300, 20 000]); the loop comes out at least this
            long and at most four grid pitches (8 corner radii) longer: the last bump and
            the chicanes overshoot it (on 200 tracks of 1.5 km: by 0.3-3.4 pitches hard,
            0.1-2.0 easy).
        width: Corridor width (m, in [3, 12]).
        difficulty: 0 (easy) .. 1 (hard), or ``"easy"``, ``"medium"``, ``"hard"``: the corner
            radius, the share of hairpins and of chicanes (:func:`settings`).
        name: The track's name (default ``procgen-<seed>``).

    Returns:
        The :class:`~mjdrive.centerline.Track`: fixed start at the entry of the longest
        straight, goal one full lap.

    Raises:
        ValueError: a bad argument, naming it and what it takes.
    """
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    ok = isinstance(length, numbers.Real) and not isinstance(length, (bool, np.bool_))
    if not (ok and MIN_LENGTH <= float(length) <= MAX_LENGTH):
        raise ValueError(
            f"length must be a loop length in metres in [{MIN_LENGTH:g}, {MAX_LENGTH:g}], "
            f"got {length!r}"
        )
    s = settings(difficulty, width)
    rng = np.random.default_rng(int(seed))
    loop = _grow_loop(rng, float(length), s)
    loop = loop[::-1] if rng.random() < 0.5 else loop  # either way round
    loop = _rotate_to_start(loop)
    chicanes = _place_chicanes(rng, loop, s)
    points = _draw(loop, s, chicanes)
    return Track.from_points(points, float(width), name=name or f"procgen-{int(seed)}")


# ---------------------------------------------------------------------- the loop of cells
def _grow_loop(rng: np.random.Generator, length: float, s: Settings) -> list[tuple[int, int]]:
    """A simple loop of grid cells whose drawn length reaches ``length``."""
    a, b = int(rng.integers(2, 5)), int(rng.integers(2, 5))
    loop = (
        [(x, 0) for x in range(a)]
        + [(a - 1, y) for y in range(1, b)]
        + [(x, b - 1) for x in range(a - 2, -1, -1)]
        + [(0, y) for y in range(b - 2, 0, -1)]
    )
    occupied = set(loop)
    pitch = s.pitch
    side = max(a, b, math.ceil(math.sqrt(length / (0.9 * pitch) / _FILL)))
    box = [-(side - a) // 2, -(side - b) // 2]
    box += [box[0] + side - 1, box[1] + side - 1]  # xmin, ymin, xmax, ymax
    k_max = max(1, round(s.max_lane / pitch))
    q_max = max(2, round(s.max_lane / (2 * pitch)))
    failures = 0
    current = _loop_length(loop, pitch)
    while current < length:
        i = int(rng.integers(len(loop)))
        q = 1 if rng.random() < s.hairpin_share else int(rng.integers(2, q_max + 1))
        k = int(rng.integers(max(1, k_max // 3), k_max + 1))
        k = min(k, max(1, math.ceil((length - current) / (2 * pitch))))
        sign = 1 if rng.random() < 0.5 else -1
        grown = _bump(loop, occupied, i, q, k, sign, box)
        if grown is None:
            failures += 1
            if failures >= _PATIENCE:  # boxed in: give it room
                box = [box[0] - 1, box[1] - 1, box[2] + 1, box[3] + 1]
                failures = 0
            continue
        failures = 0
        loop = grown
        current = _loop_length(loop, pitch)
    return loop


def _bump(loop, occupied, i, q, k, sign, box):
    """The loop with cells ``i .. i + q`` (a straight stretch) pushed ``k`` cells aside to
    the left (``sign`` 1) or right, or ``None`` where that needs a taken cell.

    The new cells are the two sides and the far end of a ``(q + 1) x k`` rectangle on the
    stretch; the stretch's inner cells leave the loop. Cells inside the rectangle cannot be
    on the loop (the loop would have to cross the new cells to reach them), so the new
    cells being free keeps the loop simple.
    """
    n = len(loop)
    if q + 1 >= n:
        return None
    a = loop[i]
    d = (loop[(i + 1) % n][0] - a[0], loop[(i + 1) % n][1] - a[1])
    for j in range(2, q + 1):  # a straight stretch of q + 1 cells
        if loop[(i + j) % n] != (a[0] + j * d[0], a[1] + j * d[1]):
            return None
    nx, ny = -sign * d[1], sign * d[0]
    b = (a[0] + q * d[0], a[1] + q * d[1])
    cells = [(a[0] + m * nx, a[1] + m * ny) for m in range(1, k + 1)]
    cells += [(a[0] + k * nx + j * d[0], a[1] + k * ny + j * d[1]) for j in range(1, q + 1)]
    cells += [(b[0] + m * nx, b[1] + m * ny) for m in range(k - 1, 0, -1)]
    for x, y in cells:
        if (x, y) in occupied or not (box[0] <= x <= box[2] and box[1] <= y <= box[3]):
            return None
    rotated = loop[i:] + loop[:i]
    for cell in rotated[1:q]:
        occupied.discard(cell)
    occupied.update(cells)
    return [a, *cells, *rotated[q:]]


def _turns(loop) -> list[int]:
    """Per cell: 0 straight through, +1 a left corner, -1 a right corner."""
    out = []
    n = len(loop)
    for i in range(n):
        (px, py), (x, y), (nx, ny) = loop[i - 1], loop[i], loop[(i + 1) % n]
        cross = (x - px) * (ny - y) - (y - py) * (nx - x)
        out.append((cross > 0) - (cross < 0))
    return out


_CORNER = 6 * math.sin(math.radians(ARC_STEP / 2))  # drawn length of a corner cell / pitch


def _loop_length(loop, pitch: float) -> float:
    """The drawn length of the loop, chicanes aside (m)."""
    corners = sum(1 for t in _turns(loop) if t)
    return pitch * ((len(loop) - corners) + corners * _CORNER)


def _straight_runs(loop) -> list[tuple[int, int]]:
    """``(first index, cells)`` of every maximal run of straight cells, in loop order
    (a run never wraps: index 0 starts a run or is a corner)."""
    runs, i, turns = [], 0, _turns(loop)
    while i < len(loop):
        if turns[i]:
            i += 1
            continue
        j = i
        while j < len(loop) and not turns[j]:
            j += 1
        runs.append((i, j - i))
        i = j
    return runs


def _rotate_to_start(loop):
    """The loop rotated so that cell 0 is the first of the longest straight run."""
    turns = _turns(loop)
    if all(turns):  # cannot happen on a grown loop; keep the loop as it is
        return loop
    first = next(i for i, t in enumerate(turns) if t)  # a corner: runs start after it
    loop = loop[first + 1 :] + loop[: first + 1]
    start, _ = max(_straight_runs(loop), key=lambda run: (run[1], -run[0]))
    return loop[start:] + loop[:start]


def _place_chicanes(rng, loop, s: Settings) -> dict[int, int]:
    """``{first cell of a straight run: side (+1 left, -1 right)}`` of the chicanes.

    A run gets one when it is long enough for two S-bends with a straight cell before and
    after them and every cell beside it on that side is free (the jog then keeps more than
    a pitch from any other lane); never the start's run.
    """
    occupied = set(loop)
    pitch = s.pitch
    out = {}
    for first, cells in _straight_runs(loop):
        if first == 0 or (cells - 2) * pitch < 2 * s.chicane_radius:
            continue
        if rng.random() >= s.chicane_share:
            continue
        a, b = loop[first - 1], loop[first]
        d = (b[0] - a[0], b[1] - a[1])
        sides = [1, -1] if rng.random() < 0.5 else [-1, 1]
        for sign in sides:
            nx, ny = -sign * d[1], sign * d[0]
            beside = ((x + nx, y + ny) for x, y in loop[first : first + cells])
            if not any(c in occupied for c in beside):
                out[first] = sign
                break
    return out


# ---------------------------------------------------------------------- drawing
def _draw(loop, s: Settings, chicanes: dict[int, int]) -> np.ndarray:
    """The centerline points of the loop (the first: the entry of cell 0)."""
    pitch, r = s.pitch, s.corner_radius
    n = len(loop)
    runs, turns = dict(_straight_runs(loop)), _turns(loop)
    centre = np.asarray(loop, dtype=float) * pitch
    edge = 0.5 * (centre + np.roll(centre, 1, axis=0))  # edge[i]: the entry of cell i
    points = [edge[0]]
    i = 0
    while i < n:
        exit_ = edge[(i + 1) % n]
        if i in chicanes:
            cells = runs[i]
            points += _chicane(edge[i], loop, i, cells, s, chicanes[i], edge[(i + cells) % n])
            i += cells
            continue
        entry = edge[i]
        if turns[i]:  # a corner: a quarter circle about the shared cell corner
            pivot = entry + exit_ - centre[i]
            a0 = math.degrees(math.atan2(entry[1] - pivot[1], entry[0] - pivot[0]))
            a0 = round(a0 / 90.0) * 90.0  # exact: the corner lies on the cell's grid
            turn = float(turns[i])
            steps = round(90.0 / ARC_STEP)
            for m in range(1, steps):
                a = math.radians(a0 + turn * ARC_STEP * m)
                points.append(pivot + r * np.array([math.cos(a), math.sin(a)]))
        points.append(exit_)
        i += 1
    return np.asarray(points[:-1])  # the last point is the first: the loop closes on it


def _chicane(entry, loop, i, cells, s: Settings, sign, exit_) -> list[np.ndarray]:
    """The points after ``entry`` of a straight run of ``cells`` cells (``i`` the first)
    ending at ``exit_``, with a chicane on its middle cells: an S out to the ``sign`` side
    (+1 left) and an S back, on arcs of ``s.chicane_radius``."""
    pitch = s.pitch
    d = np.subtract(loop[i + 1], loop[i])
    start = entry + pitch * d
    heading = round(math.degrees(math.atan2(d[1], d[0])) / 90.0) * 90.0
    t = Turtle(start[0], start[1], heading, arc_step_deg=ARC_STEP)
    rc, ang = s.chicane_radius, CHICANE_ANGLE * sign
    s_len = 2 * rc * math.sin(math.radians(CHICANE_ANGLE))  # along the run, per S
    middle = (cells - 2) * pitch - 2 * s_len
    t.arc(rc, ang).arc(rc, -ang).straight(middle).arc(rc, -ang).arc(rc, ang)
    drawn = [np.asarray(p) for p in t.points]
    drawn[-1] = exit_ - pitch * d  # where the Turtle ends up to rounding: the grid's point
    return [*drawn, exit_]
