"""Projection of points onto a track's centerline: the arc length and lateral offset.

The queries of :meth:`mjdrive.centerline.Track.project` and
:meth:`~mjdrive.centerline.Track.project_batch`, and the segment tables they search, which
the track builds once and caches. Pure numpy and plain Python, like the geometry.
"""

from __future__ import annotations

import bisect
import math

import numpy as np


def project_all(segments, cumulative_s, length: float, x: float, y: float) -> tuple[float, float]:
    """``(s, lateral)`` of ``(x, y)`` over every segment (:meth:`Track.project` without
    a hint).

    Args:
        segments: The track's ``(start points, direction vectors, squared lengths)`` of its
            segments.
        cumulative_s: :attr:`Track.cumulative_s`.
        length: :attr:`Track.length`.
    """
    # Every segment: exact, and cheap for a few thousand.
    a, d, len2 = segments
    px, py = x - a[:, 0], y - a[:, 1]
    t = np.clip((px * d[:, 0] + py * d[:, 1]) / len2, 0.0, 1.0)
    dist2 = (d[:, 0] * t - px) ** 2 + (d[:, 1] * t - py) ** 2
    k = int(dist2.argmin())
    s = float(cumulative_s[k] + t[k] * math.sqrt(len2[k]))
    cross = float(d[k, 0] * py[k] - d[k, 1] * px[k])
    return s % length, math.copysign(math.sqrt(float(dist2[k])), cross)


def project_near(tables, width: float, x: float, y: float, s_hint: float) -> tuple[float, float]:
    """:meth:`Track.project` over the few segments within the hint window, in plain Python
    (a handful of segments: faster than numpy's per-call overhead).

    Args:
        tables: The track's :func:`near_tables`.
        width: The corridor width (m): the window is ``2 * width + 5`` m either side.
    """
    segs, cum, n, length = tables
    window = 2.0 * width + 5.0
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
    arrays, x: np.ndarray, y: np.ndarray, s_hint: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`Track.project_batch` over the track's :func:`near_arrays`."""
    table, cum, n, length, window = arrays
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


def near_arrays(tables, width: float):
    """:func:`near_tables` as arrays for :func:`project_batch`: every segment twice in a
    row, and the window either side."""
    segs, cum, n, length = tables
    table = np.array(segs, dtype=np.float64).T
    window = 2.0 * width + 5.0  # as in project_near
    pair = np.array([[-window], [window]])
    return np.concatenate([table, table], axis=1), np.array(cum), n, length, pair


def near_tables(segments, cumulative_s):
    """Per segment ``(ax, ay, dx, dy, squared length, length, s at its start)``, the
    segments' start arc lengths, their count and the loop length (of the arguments of
    :func:`project_all`)."""
    a, d, l2 = segments
    cum = cumulative_s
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
