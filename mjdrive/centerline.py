"""Centerline geometry of a closed, walled track: the single source of truth.

Everything the simulator needs about the track — walls, checkpoints, start poses, arc-length
progress — derives from one closed centerline polyline plus a corridor width. This module is
pure numpy (no MuJoCo), so it can be tested and reused on its own.

Arc length ``s`` is measured along the centerline from the fixed start (``s = 0``) in the
driving direction; ``goal_s`` is where the start-to-goal traversal ends.

The geometry lives here, on :class:`Track`; its queries that need more than a few lines
live in sibling modules, which the track calls: :mod:`mjdrive.track_projection` (the
projection onto the centerline and its segment tables), :mod:`mjdrive.track_validation` (the
parameters' defaults and limits, the input checks, :class:`TrackError`) and
:mod:`mjdrive.track_files` (the centerline CSV on disk; :mod:`mjdrive.track_csv` parses it).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import os
from pathlib import Path

import numpy as np

from mjdrive import track_files, track_projection
from mjdrive import track_validation as checks
from mjdrive.track_validation import (
    DEFAULT_CHECKPOINT_SPACING,
    DEFAULT_WALL_THICKNESS,
    DEFAULT_WIDTH,
    MAX_CHECK_SAMPLES,
    MAX_COORDINATE,
    TrackError,
)

__all__ = [
    "DEFAULT_CHECKPOINT_SPACING",
    "DEFAULT_WALL_THICKNESS",
    "DEFAULT_WIDTH",
    "MAX_CHECK_SAMPLES",
    "MAX_COORDINATE",
    "Track",
    "TrackError",
    "load_track",
    "wrap_angle",
]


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
        pts = checks.validate_points(points)
        width = checks.positive_metres("width", width)
        checkpoint_spacing = checks.positive_metres("checkpoint_spacing", checkpoint_spacing)
        wall_thickness = checks.positive_metres("wall_thickness", wall_thickness)
        name = checks.track_name(name)
        start = checks.optional_xy("start_xy", start_xy)
        goal = checks.optional_xy("goal_xy", goal_xy)
        if start is not None:
            pts = checks.reindex_at(pts, start)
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
            return track_projection.project_near(self._near, self.width, x, y, s_hint)
        return track_projection.project_all(self._segments, self.cumulative_s, self.length, x, y)

    @functools.cached_property
    def _near(self):
        """The segment tables of the hinted projections, built once. A ``cached_property``,
        not ``_cached`` as the others: :meth:`project` reads it on every env step, and after
        the first read it is a plain attribute, where ``_cached`` costs a lambda and two dict
        lookups per read."""
        return track_projection.near_tables(self._segments, self.cumulative_s)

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
        arrays = _cached(
            self, "_near_np", lambda: track_projection.near_arrays(self._near, self.width)
        )
        return track_projection.project_batch(arrays, x, y, s_hint)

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
        checks.check_drivable(self)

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
        track_files.write_csv(self, path)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, name: str | None = None) -> Track:
        """Reads a centerline CSV: ``x,y`` rows, optional ``# key: value`` headers.

        A header row of column names is accepted (``x,y``, ``X;Y``, ``"x","y"``,
        ``x_m,y_m``, ...; with more columns the ones named ``x`` and ``y`` are used), as are
        ``;``, tab or space delimiters, blank lines, a UTF-8 byte-order mark and spaces around
        cells. Any other non-number raises :class:`TrackError` naming the line.
        """
        path = Path(path)
        params, points, goal_s = track_files.read_csv(path)
        track = cls.from_points(
            points,
            params["width"],
            name=name or params["name"] or path.stem,
            checkpoint_spacing=params["checkpoint_spacing"],
            wall_thickness=params["wall_thickness"],
        )
        if goal_s is not None:
            goal_s = track_files.checked_goal(path, goal_s, track.length)
            track = dataclasses.replace(track, goal_s=goal_s)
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
