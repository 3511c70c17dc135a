"""Centerline geometry of a closed, walled track: the single source of truth.

Everything the simulator needs about the track — walls, checkpoints, start poses, arc-length
progress — derives from one closed centerline polyline plus a corridor width. This module is
pure numpy (no MuJoCo), so it can be tested and reused on its own.

Arc length ``s`` is measured along the centerline from the fixed start (``s = 0``) in the
driving direction; ``goal_s`` is where the start-to-goal traversal ends.

Why one module of ~590 lines: :class:`Track` is one frozen dataclass whose geometric queries
(arc length, normals, walls, checkpoints, projection, drivability) share cached arrays;
splitting it would scatter one object. The CSV format lives in :mod:`mjdrive.track_csv`.
"""

from __future__ import annotations

import bisect
import dataclasses
import math
import os
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from mjdrive.track_csv import CenterlineCsvError, parse_centerline_csv

#: Default corridor width (m): five car widths of the default car.
DEFAULT_WIDTH = 4.0
#: Default spacing between checkpoints along the centerline (m); the paper: "control points".
DEFAULT_CHECKPOINT_SPACING = 25.0
#: Default wall thickness (m); only used for the self-clearance check and the MJCF boxes.
DEFAULT_WALL_THICKNESS = 0.2


class TrackError(ValueError):
    """A centerline that cannot form a drivable, non-overlapping track."""


@dataclasses.dataclass(frozen=True, eq=False)
class Track:
    """A closed walled corridor built from a centerline.

    Build one with :meth:`Track.from_points` or :func:`load_track`; the constructor expects
    already-validated arrays.

    Attributes:
        name: Identifier used for file names (``models/tracks/<name>.xml``).
        centerline: ``(N, 2)`` closed polyline (last point != first point), point 0 at the
            fixed start, in driving order.
        width: Corridor width (m), wall face to wall face.
        goal_s: Arc length of the goal (m); the traversal from start to goal.
        checkpoint_spacing: Target spacing of checkpoints (m).
        wall_thickness: Thickness of the wall boxes (m).
    """

    name: str
    centerline: np.ndarray
    width: float
    goal_s: float
    checkpoint_spacing: float = DEFAULT_CHECKPOINT_SPACING
    wall_thickness: float = DEFAULT_WALL_THICKNESS

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_points(
        cls,
        points: np.ndarray,
        width: float = DEFAULT_WIDTH,
        *,
        name: str = "custom",
        start_xy: tuple[float, float] | None = None,
        goal_xy: tuple[float, float] | None = None,
        checkpoint_spacing: float = DEFAULT_CHECKPOINT_SPACING,
        wall_thickness: float = DEFAULT_WALL_THICKNESS,
    ) -> Track:
        """Validates a closed centerline and builds a track from it.

        Args:
            points: ``(N, 2)`` centerline points in driving order; the loop closes from the
                last point back to the first (do not repeat the first point).
            width: Corridor width in metres.
            name: Track name.
            start_xy: Fixed start; projected onto the centerline, which is re-indexed so the
                start is arc length 0. Defaults to the first point.
            goal_xy: Goal; projected onto the centerline. Defaults to the start, i.e. one
                full lap.
            checkpoint_spacing: Target checkpoint spacing in metres.
            wall_thickness: Wall thickness in metres.

        Returns:
            The track.

        Raises:
            TrackError: malformed input, a turn tighter than half the width, or a corridor
                that overlaps itself.
        """
        pts = _validate_points(points)
        width = _positive_metres("width", width)
        checkpoint_spacing = _positive_metres("checkpoint_spacing", checkpoint_spacing)
        wall_thickness = _positive_metres("wall_thickness", wall_thickness)
        if not isinstance(name, str) or not name or name != name.strip() or "\n" in name:
            raise TrackError(
                f"track name must be a non-empty one-line string without edge spaces, got {name!r}"
            )
        start = _optional_xy("start_xy", start_xy)
        goal = _optional_xy("goal_xy", goal_xy)
        if start is not None:
            pts = _reindex_at(pts, start)
        provisional = cls(name, pts, width, 0.0, checkpoint_spacing, wall_thickness)
        goal_s = provisional.length
        if goal is not None:
            goal_s, _ = provisional.project(float(goal[0]), float(goal[1]))
            if goal_s < 1e-6:
                goal_s = provisional.length
        track = cls(name, pts, width, float(goal_s), checkpoint_spacing, wall_thickness)
        track.check_drivable()
        return track

    # ------------------------------------------------------------------ basic geometry
    @property
    def closed(self) -> np.ndarray:
        """The centerline with the first point repeated at the end, ``(N + 1, 2)``."""
        return _cached(self, "_closed", lambda: np.vstack([self.centerline, self.centerline[:1]]))

    @property
    def _segments(self):
        """Cached ``(start points, direction vectors, squared lengths)`` of the segments."""

        def compute():
            a = self.closed[:-1]
            d = np.diff(self.closed, axis=0)
            return a, d, np.sum(d * d, axis=1)

        return _cached(self, "_segs", compute)

    @property
    def segment_lengths(self) -> np.ndarray:
        return _cached(
            self, "_seglen", lambda: np.linalg.norm(np.diff(self.closed, axis=0), axis=1)
        )

    @property
    def cumulative_s(self) -> np.ndarray:
        """Arc length at every centerline vertex, ``(N + 1,)``, ending at :attr:`length`."""
        return _cached(
            self, "_cum", lambda: np.concatenate([[0.0], np.cumsum(self.segment_lengths)])
        )

    @property
    def length(self) -> float:
        """Length of the whole closed loop (m)."""
        return float(self.cumulative_s[-1])

    @property
    def start_xy(self) -> np.ndarray:
        return self.centerline[0].copy()

    @property
    def goal_xy(self) -> np.ndarray:
        return self.point_at(self.goal_s)

    def point_at(self, s: float | np.ndarray) -> np.ndarray:
        """Centerline point(s) at arc length ``s`` (wrapped around the loop)."""
        s = np.mod(np.asarray(s, dtype=float), self.length)
        cum = self.cumulative_s
        i = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(self.centerline) - 1)
        t = (s - cum[i]) / self.segment_lengths[i]
        closed = self.closed
        return closed[i] + (closed[i + 1] - closed[i]) * np.asarray(t)[..., None]

    def heading_at(self, s: float | np.ndarray) -> np.ndarray:
        """Driving direction (rad) of the centerline at arc length ``s``."""
        s = np.mod(np.asarray(s, dtype=float), self.length)
        i = np.clip(
            np.searchsorted(self.cumulative_s, s, side="right") - 1, 0, len(self.centerline) - 1
        )
        d = self.closed[i + 1] - self.closed[i]
        return np.arctan2(d[..., 1], d[..., 0])

    @property
    def vertex_normals(self) -> np.ndarray:
        """Unit left normals at the vertices (average of the adjacent segment normals)."""

        def compute():
            d = np.diff(self.closed, axis=0)
            t = d / np.linalg.norm(d, axis=1, keepdims=True)
            seg_n = np.stack([-t[:, 1], t[:, 0]], axis=1)
            prev = np.roll(seg_n, 1, axis=0)
            n = seg_n + prev
            # Miter so the corridor keeps its width through corners.
            n /= np.linalg.norm(n, axis=1, keepdims=True)
            cos_half = np.clip(np.sum(n * seg_n, axis=1, keepdims=True), 0.2, 1.0)
            return n / cos_half

        return _cached(self, "_vn", compute)

    @property
    def left_wall(self) -> np.ndarray:
        """Left wall face polyline ``(N, 2)`` (closed implicitly)."""
        return self.centerline + self.vertex_normals * (self.width / 2)

    @property
    def right_wall(self) -> np.ndarray:
        """Right wall face polyline ``(N, 2)`` (closed implicitly)."""
        return self.centerline - self.vertex_normals * (self.width / 2)

    # ------------------------------------------------------------------ checkpoints, starts
    @property
    def checkpoint_s(self) -> np.ndarray:
        """Arc lengths of the checkpoints: evenly spaced around the whole loop, first at 0."""
        n = max(3, int(round(self.length / self.checkpoint_spacing)))
        return np.arange(n) * (self.length / n)

    @property
    def checkpoints(self) -> np.ndarray:
        """Checkpoint positions ``(M, 2)`` on the centerline."""
        return self.point_at(self.checkpoint_s)

    def start_pose(self, s: float = 0.0, lateral: float = 0.0, yaw_offset: float = 0.0):
        """A car pose ``(x, y, yaw)`` at arc length ``s``, heading along the track.

        Args:
            s: Arc length (m), wrapped around the loop.
            lateral: Offset to the left of the centerline (m).
            yaw_offset: Offset from the track heading (rad).
        """
        p = self.point_at(s)
        yaw = float(self.heading_at(s))
        normal = np.array([-np.sin(yaw), np.cos(yaw)])
        x, y = p + lateral * normal
        return float(x), float(y), float(_wrap(yaw + yaw_offset))

    # ------------------------------------------------------------------ projection
    def project(self, x: float, y: float, s_hint: float | None = None) -> tuple[float, float]:
        """Projects a point onto the centerline.

        Args:
            x: Point x (m).
            y: Point y (m).
            s_hint: Previous arc length of the same object. When given, only segments within
                ``2 * width + 5`` m of arc length around the hint are searched (fast), so a
                car can't jump to a neighbouring lane behind a wall; else all segments.

        Returns:
            ``(s, lateral)``: arc length in ``[0, length)`` and signed offset (left positive).
        """
        if s_hint is not None:
            return self._project_near(x, y, s_hint)
        # Every segment: exact, and cheap for a few thousand.
        a, d, len2 = self._segments
        px, py = x - a[:, 0], y - a[:, 1]
        t = np.clip((px * d[:, 0] + py * d[:, 1]) / len2, 0.0, 1.0)
        dist2 = (d[:, 0] * t - px) ** 2 + (d[:, 1] * t - py) ** 2
        k = int(dist2.argmin())
        s = float(self.cumulative_s[k] + t[k] * math.sqrt(len2[k]))
        cross = float(d[k, 0] * py[k] - d[k, 1] * px[k])
        return s % self.length, math.copysign(math.sqrt(float(dist2[k])), cross)

    def _project_near(self, x: float, y: float, s_hint: float) -> tuple[float, float]:
        """:meth:`project` over the few segments within the hint window, in plain Python
        (a handful of segments: faster than numpy's per-call overhead)."""
        segs, cum, n, length = _cached(self, "_near", self._near_tables)
        window = 2.0 * self.width + 5.0
        lo = bisect.bisect_right(cum, (s_hint - window) % length) - 1
        hi = bisect.bisect_right(cum, (s_hint + window) % length) - 1
        if hi < lo:
            hi += n
        best = (math.inf, 0.0, 0.0)
        for i in range(lo, hi + 1):
            ax, ay, dx, dy, len2, seglen, s0 = segs[i % n]
            px, py = x - ax, y - ay
            t = (px * dx + py * dy) / len2
            t = 0.0 if t < 0.0 else (1.0 if t > 1.0 else t)
            fx, fy = dx * t - px, dy * t - py
            dist2 = fx * fx + fy * fy
            if dist2 < best[0]:
                best = (dist2, s0 + t * seglen, dx * py - dy * px)
        dist2, s, cross = best
        return s % length, math.copysign(math.sqrt(dist2), cross)

    def project_batch(
        self, x: np.ndarray, y: np.ndarray, s_hint: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`project` of many points, each with its own ``s_hint``, in numpy.

        Element for element bit-identical to ``project(x[i], y[i], s_hint=s_hint[i])`` for
        finite inputs: the same segments in the same order, the same float operations, the
        first of equal distances wins. ``mjdrive.vector`` relies on it.

        Args:
            x: ``(N,)`` point x (m), finite.
            y: ``(N,)`` point y (m), finite.
            s_hint: ``(N,)`` previous arc lengths of the same objects (m).

        Returns:
            ``(s, lateral)``: two ``(N,)`` arrays, as :meth:`project` returns them.
        """
        table, cum, n, length, window = _cached(self, "_near_np", self._near_arrays)
        x, y, s_hint = (np.asarray(v, dtype=np.float64) for v in (x, y, s_hint))
        lo, hi = cum.searchsorted(np.mod(s_hint + window, length), "right") - 1
        span = (hi - lo) % n  # segments lo .. lo + span; the window may wrap past the start
        k = np.arange(int(span.max()) + 1 if len(span) else 1)
        # table holds every segment twice in a row, so lo + k needs no wrap-around.
        ax, ay, dx, dy, len2, seglen, s0 = table[:, lo[:, None] + k]  # (N, K) each
        px, py = x[:, None] - ax, y[:, None] - ay
        # Clamped to [0, 1]: max/min may differ from the scalar's comparisons only in the
        # sign of a zero t, which changes neither s0 + t * seglen nor the distance.
        t = np.minimum(np.maximum((px * dx + py * dy) / len2, 0.0), 1.0)
        fx, fy = dx * t - px, dy * t - py
        dist2 = np.where(k <= span[:, None], fx * fx + fy * fy, np.inf)
        best = (np.arange(len(x)), dist2.argmin(axis=1))
        s = s0[best] + t[best] * seglen[best]
        cross = dx[best] * py[best] - dy[best] * px[best]
        return np.mod(s, length), np.copysign(np.sqrt(dist2[best]), cross)

    def _near_arrays(self):
        segs, cum, n, length = self._near_tables()
        table = np.array(segs, dtype=np.float64).T
        window = 2.0 * self.width + 5.0  # as in _project_near
        pair = np.array([[-window], [window]])
        return np.concatenate([table, table], axis=1), np.array(cum), n, length, pair

    def _near_tables(self):
        a, d, l2 = self._segments
        cum = self.cumulative_s
        segs = list(
            zip(
                a[:, 0].tolist(),
                a[:, 1].tolist(),
                d[:, 0].tolist(),
                d[:, 1].tolist(),
                l2.tolist(),
                np.sqrt(l2).tolist(),
                cum[:-1].tolist(),
                strict=True,
            )
        )
        return segs, cum[:-1].tolist(), len(segs), float(cum[-1])

    def forward_distance(self, s_from: float, s_to: float) -> float:
        """Signed arc length from ``s_from`` to ``s_to``, the shorter way around the loop."""
        d = (s_to - s_from) % self.length
        return float(d - self.length if d > self.length / 2 else d)

    # ------------------------------------------------------------------ validation
    def check_drivable(self) -> None:
        """Raises :class:`TrackError` if turns are too tight or the corridor overlaps itself.

        Two places of the centerline that are far apart along the loop must be at least one
        corridor width plus two wall thicknesses apart in the plane. Places on one arc of any
        radius satisfy ``arc <= pi/2 * chord``, so only pairs with a longer arc separation than
        that are true overlaps.
        """
        radius = self.min_turn_radius()
        if radius < self.width / 2:
            raise TrackError(
                f"track {self.name!r}: a turn of radius {radius:.2f} m is tighter than half the "
                f"corridor width ({self.width / 2:.2f} m), so the inner wall would fold; use "
                "wider turns or a narrower corridor"
            )
        clearance = self.width + 2 * self.wall_thickness
        # 0.5 m (finer for narrow corridors), but never under 1/16 of the clearance: each
        # sample then has at most ~32 neighbours to compare (thin walls around a hair-thin
        # corridor once made every sample a neighbour of every other, and ran out of memory)
        step = max(min(0.5, self.width / 4), clearance / 16)
        if self.length / step > MAX_CHECK_SAMPLES:
            raise TrackError(
                f"track {self.name!r}: a {self.length:.3g} m loop with a {self.width:.3g} m "
                f"corridor needs {self.length / step:.3g} samples to check for overlaps (at most "
                f"{MAX_CHECK_SAMPLES}); use a shorter loop or a wider corridor"
            )
        s = np.arange(0.0, self.length, step)
        pts = self.point_at(s)
        pairs = cKDTree(pts).query_pairs(clearance * 0.999, output_type="ndarray")
        if len(pairs):
            arc = np.abs(s[pairs[:, 0]] - s[pairs[:, 1]])
            arc = np.minimum(arc, self.length - arc)
            chord = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
            bad = arc > (np.pi / 2) * np.maximum(chord, 1e-9) + 1.0
            if np.any(bad):
                j = int(np.argmax(bad))
                a, b = pairs[j]
                raise TrackError(
                    f"track {self.name!r} overlaps itself: the corridor at arc length "
                    f"{s[a]:.1f} m {tuple(np.round(pts[a], 2))} comes within {chord[j]:.2f} m of "
                    f"arc length {s[b]:.1f} m {tuple(np.round(pts[b], 2))}; centerlines must stay "
                    f">= {clearance:.2f} m apart (width + 2 x wall thickness)"
                )

    def min_turn_radius(self) -> float:
        """Smallest effective turn radius of the polyline (m).

        For a segment of length ``L`` between vertices turning by ``a1`` and ``a2``, the
        mitered wall on the inner side shrinks by ``w/2 * (tan(a1/2) + tan(a2/2))``; it folds
        when that exceeds ``L``. The effective radius ``L / (tan(a1/2) + tan(a2/2))`` equals
        ``r cos(step/2)`` on a polygon drawn on a circle of radius ``r``.
        """
        d = np.diff(self.closed, axis=0)
        heading = np.arctan2(d[:, 1], d[:, 0])
        turn = _wrap(heading - np.roll(heading, 1))  # turn at the start vertex of each segment
        half = np.tan(np.clip(turn, -3.0, 3.0) / 2)
        shrink = half + np.roll(half, -1)  # left side shrinks on left turns
        shrink = np.abs(shrink)
        with np.errstate(divide="ignore"):
            r = self.segment_lengths / shrink
        return float(np.min(r))

    # ------------------------------------------------------------------ files
    def save_csv(self, path: str | os.PathLike) -> None:
        """Writes the centerline CSV with the track parameters as ``# key: value`` headers.

        Numbers are written as the shortest text that reads back to the same float, so
        :meth:`from_csv` rebuilds this exact track (same points, width and goal).
        """
        header = [
            f"name: {self.name}",
            f"width: {self.width!r}",
            f"goal_s: {self.goal_s!r}",
            f"checkpoint_spacing: {self.checkpoint_spacing!r}",
            f"wall_thickness: {self.wall_thickness!r}",
            "columns: x,y (metres; closed loop; row 0 is the fixed start)",
        ]
        rows = [f"{float(x)!r},{float(y)!r}" for x, y in self.centerline]
        text = "".join(f"# {h}\n" for h in header) + "\n".join(rows) + "\n"
        Path(path).write_text(text, encoding="utf-8")

    @classmethod
    def from_csv(cls, path: str | os.PathLike, name: str | None = None) -> Track:
        """Reads a centerline CSV: ``x,y`` rows, optional ``# key: value`` headers.

        A header row of column names is accepted (``x,y``, ``X;Y``, ``"x","y"``,
        ``x_m,y_m``, ...; with more columns the ones named ``x`` and ``y`` are used), as are
        ``;``, tab or space delimiters, blank lines, a UTF-8 byte-order mark and spaces around
        cells. Any other non-number raises :class:`TrackError` naming the line.
        """
        path = Path(path)
        if not path.is_file():
            raise TrackError(f"track file {str(path)!r} does not exist")
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (UnicodeDecodeError, OSError) as e:
            raise TrackError(f"track file {str(path)!r} is not a readable text CSV: {e}") from None
        try:
            meta, points = parse_centerline_csv(text, str(path))
        except CenterlineCsvError as e:
            raise TrackError(str(e)) from None
        try:
            width = float(meta.get("width", DEFAULT_WIDTH))
            spacing = float(meta.get("checkpoint_spacing", DEFAULT_CHECKPOINT_SPACING))
            thickness = float(meta.get("wall_thickness", DEFAULT_WALL_THICKNESS))
            goal_s = float(meta["goal_s"]) if "goal_s" in meta else None
        except ValueError as e:
            raise TrackError(f"track file {str(path)!r} has a bad header value: {e}") from None
        track = cls.from_points(
            points,
            width,
            name=name or meta.get("name") or path.stem,
            checkpoint_spacing=spacing,
            wall_thickness=thickness,
        )
        if goal_s is not None:
            # a goal a rounding error past the loop is the full lap (goal_s = length): files
            # written before save_csv kept every digit rounded the points to 0.1 mm
            tolerance = 1e-6 + 1e-4 * track.length
            if not (0 < goal_s <= track.length + tolerance):
                raise TrackError(
                    f"track file {str(path)!r}: goal_s={goal_s!r} m is outside (0, "
                    f"{track.length!r}], the loop length of its points; fix the goal_s header "
                    "or drop it for a full lap"
                )
            track = dataclasses.replace(track, goal_s=min(goal_s, track.length))
        return track


def load_track(track: str | os.PathLike | Track) -> Track:
    """Resolves a shipped track name (``"paper"``, ``"oval"``, ...), a CSV path or a Track."""
    if isinstance(track, Track):
        return track
    from mjdrive import assets

    text = str(track)
    if text in assets.track_names():
        return Track.from_csv(assets.track_csv(text), name=text)
    if text.endswith(".csv") or os.sep in text:
        return Track.from_csv(text)
    raise ValueError(
        f"unknown track {text!r}: use one of {sorted(assets.track_names())}, a path to a "
        "centerline CSV, or a mjdrive.centerline.Track"
    )


# ---------------------------------------------------------------------- helpers
#: Largest |x| or |y| of a centerline point (m): beyond it the simulator's float32 rendering
#: and the wall geometry lose centimetre precision.
MAX_COORDINATE = 1e6
#: Most arc-length samples :meth:`Track.check_drivable` may take (100 km of track at the 0.5 m
#: step of a 4 m corridor; the paper track takes 14 000).
MAX_CHECK_SAMPLES = 200_000


def _positive_metres(name: str, value) -> float:
    """``value`` as a finite float > 0, else :class:`TrackError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TrackError(f"{name} must be a positive number of metres, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise TrackError(f"{name} must be a positive number of metres, got {value!r}")
    return value


def _optional_xy(name: str, value) -> np.ndarray | None:
    """``value`` as a finite ``(2,)`` array (or None), else :class:`TrackError`."""
    if value is None:
        return None
    try:
        xy = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        xy = None
    if (
        xy is None
        or xy.shape != (2,)
        or not np.all(np.isfinite(xy))
        or np.max(np.abs(xy)) > MAX_COORDINATE
    ):
        raise TrackError(
            f"{name} must be None or an (x, y) pair in metres within {MAX_COORDINATE:.0e} m of "
            f"the origin, got {value!r}"
        )
    return xy


def _validate_points(points) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise TrackError("centerline points must be an (N, 2) array of numbers") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise TrackError(f"centerline points must have shape (N, 2), got {pts.shape}")
    if len(pts) < 3:
        raise TrackError(f"a closed centerline needs at least 3 points, got {len(pts)}")
    if not np.all(np.isfinite(pts)):
        raise TrackError("centerline points contain NaN or infinite values")
    if np.max(np.abs(pts)) > MAX_COORDINATE:
        raise TrackError(
            f"centerline points reach {np.max(np.abs(pts)):.3g} m from the origin, beyond "
            f"{MAX_COORDINATE:.0e} m; shift the track near the origin (in metres)"
        )
    if np.linalg.norm(pts[0] - pts[-1]) < 1e-9:
        pts = pts[:-1]  # The loop closes implicitly; tolerate a repeated first point.
    seg = np.linalg.norm(np.diff(np.vstack([pts, pts[:1]]), axis=0), axis=1)
    keep = seg > 1e-6
    if not np.all(keep):
        pts = pts[keep]  # Drop exact duplicates.
    if len(pts) < 3:
        raise TrackError("centerline has fewer than 3 distinct points")
    return pts


def _reindex_at(pts: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Inserts the projection of ``p`` as a vertex and rotates it to index 0."""
    closed = np.vstack([pts, pts[:1]])
    a, d = closed[:-1], np.diff(closed, axis=0)
    t = np.clip(np.sum((p - a) * d, axis=1) / np.sum(d * d, axis=1), 0, 1)
    foot = a + d * t[:, None]
    i = int(np.argmin(np.sum((foot - p) ** 2, axis=1)))
    q = foot[i]
    out = np.vstack([q, pts[i + 1 :], pts[: i + 1]])
    keep = np.concatenate([[True], np.linalg.norm(np.diff(out, axis=0), axis=1) > 1e-6])
    out = out[keep]
    if np.linalg.norm(out[-1] - out[0]) < 1e-6:
        out = out[:-1]
    return out


def _wrap(angle):
    """Wraps an angle to (-pi, pi]."""
    a = np.mod(np.asarray(angle) + np.pi, 2 * np.pi) - np.pi
    return np.where(a == -np.pi, np.pi, a)


def wrap_angle(angle):
    """Wraps an angle (rad) to ``(-pi, pi]``, the ``wrap`` of the paper's eq. 7 (a float for
    a float, an array for an array; the same bits either way)."""
    if isinstance(angle, float):  # Python's % is numpy's mod (fmod, then the sign fixed)
        a = (angle + math.pi) % (2 * math.pi) - math.pi
        return math.pi if a == -math.pi else float(a)
    out = _wrap(angle)
    return float(out) if np.ndim(out) == 0 else out


def _cached(obj, key, fn):
    cache = obj.__dict__.setdefault("_cache", {})
    if key not in cache:
        cache[key] = fn()
    return cache[key]
