"""What makes a track: the defaults and limits of its parameters and their checks.

:meth:`mjdrive.centerline.Track.from_points` checks its input here (points, metres, an
``(x, y)`` pair, a name) and every built track with :func:`check_drivable`; each failure is a
:class:`TrackError` that names the problem and the fix. Pure numpy (and scipy's k-d tree).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

if TYPE_CHECKING:
    from mjdrive.centerline import Track

#: Default corridor width (m): five car widths of the default car.
DEFAULT_WIDTH = 4.0
#: Default spacing between checkpoints along the centerline (m); the paper: "control points".
DEFAULT_CHECKPOINT_SPACING = 25.0
#: Default wall thickness (m); only used for the self-clearance check and the MJCF boxes.
DEFAULT_WALL_THICKNESS = 0.2
#: Largest |x| or |y| of a centerline point (m): beyond it the simulator's float32 rendering
#: and the wall geometry lose centimetre precision.
MAX_COORDINATE = 1e6
#: Most arc-length samples :func:`check_drivable` may take (100 km of track at the 0.5 m
#: step of a 4 m corridor; the paper track takes 14 000).
MAX_CHECK_SAMPLES = 200_000


class TrackError(ValueError):
    """A centerline that cannot form a drivable, non-overlapping track."""


def check_drivable(track: Track) -> None:
    """:meth:`mjdrive.centerline.Track.check_drivable`."""
    radius = track.min_turn_radius()
    if radius < track.width / 2:
        raise TrackError(
            f"track {track.name!r}: a turn of radius {radius:.2f} m is tighter than half the "
            f"corridor width ({track.width / 2:.2f} m), so the inner wall would fold; use "
            "wider turns or a narrower corridor"
        )
    clearance = track.width + 2 * track.wall_thickness
    # 0.5 m (finer for narrow corridors), but never under 1/16 of the clearance: each
    # sample then has at most ~32 neighbours to compare (thin walls around a hair-thin
    # corridor once made every sample a neighbour of every other, and ran out of memory)
    step = max(min(0.5, track.width / 4), clearance / 16)
    if track.length / step > MAX_CHECK_SAMPLES:
        raise TrackError(
            f"track {track.name!r}: a {track.length:.3g} m loop with a {track.width:.3g} m "
            f"corridor needs {track.length / step:.3g} samples to check for overlaps (at most "
            f"{MAX_CHECK_SAMPLES}); use a shorter loop or a wider corridor"
        )
    s = np.arange(0.0, track.length, step)
    pts = track.point_at(s)
    pairs = cKDTree(pts).query_pairs(clearance * 0.999, output_type="ndarray")
    if len(pairs):
        arc = np.abs(s[pairs[:, 0]] - s[pairs[:, 1]])
        arc = np.minimum(arc, track.length - arc)
        chord = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        bad = arc > (np.pi / 2) * np.maximum(chord, 1e-9) + 1.0
        if np.any(bad):
            j = int(np.argmax(bad))
            a, b = pairs[j]
            raise TrackError(
                f"track {track.name!r} overlaps itself: the corridor at arc length "
                f"{s[a]:.1f} m {tuple(np.round(pts[a], 2))} comes within {chord[j]:.2f} m of "
                f"arc length {s[b]:.1f} m {tuple(np.round(pts[b], 2))}; centerlines must stay "
                f">= {clearance:.2f} m apart (width + 2 x wall thickness)"
            )


def track_name(name) -> str:
    """``name`` if it is a non-empty one-line string without edge spaces, else
    :class:`TrackError`."""
    if not isinstance(name, str) or not name or name != name.strip() or "\n" in name:
        raise TrackError(
            f"track name must be a non-empty one-line string without edge spaces, got {name!r}"
        )
    return name


def positive_metres(name: str, value) -> float:
    """``value`` as a finite float > 0, else :class:`TrackError` naming ``name``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.number)):
        raise TrackError(f"{name} must be a positive number of metres, got {value!r}")
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise TrackError(f"{name} must be a positive number of metres, got {value!r}")
    return value


def optional_xy(name: str, value) -> np.ndarray | None:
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


def validate_points(points) -> np.ndarray:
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


def reindex_at(pts: np.ndarray, p: np.ndarray) -> np.ndarray:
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
