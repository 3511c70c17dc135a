"""The track maps of ``mjdrive-plot``: a run's map (Fig. 3, ``track_map_<run>.png``: walls,
the part reached in red and not reached in purple, the furthest point, the best greedy
trajectory coloured by progress) and :func:`plot_track_map`, a track alone (walls,
checkpoints, start, goal, arc-length marks; ``mjdrive.centerline`` uses it for
``docs/track_<name>.png``).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

import numpy as np

from mjdrive.analysis.plot_common import Run, pyplot, save_figure

__all__ = ["load_map_track", "plot_run_map", "plot_track_map"]

_REACHED, _NOT_REACHED = "tab:red", "tab:purple"  # the paper's Fig. 3 segments


def load_map_track(name: str | None):
    """The track ``name`` for a map, or None (with a note on stderr) when there is none."""
    if not name:
        return None
    try:
        from mjdrive.centerline import load_track

        return load_track(name)
    except Exception as err:  # noqa: BLE001 - plots without the map beat no plots
        print(
            f"mjdrive-plot: cannot load track {name!r} ({err}); skipping the map", file=sys.stderr
        )
        return None


def _furthest_arc_length(run: Run) -> float | None:
    """Furthest arc length reached from the fixed start: best greedy eval, else training."""
    if run.eval.get("distance") is not None and np.isfinite(run.eval["distance"]).any():
        return float(np.nanmax(run.eval["distance"]))
    dist, start = run.metrics.get("distance"), run.metrics.get("start_arc_length")
    if dist is None or dist.size == 0:
        return None
    if start is not None:
        fixed = np.isfinite(start) & (np.abs(start) < 1e-6)
        if fixed.any():
            return float(np.nanmax(dist[fixed]))
    return float(np.nanmax(dist))


def plot_run_map(run: Run, track, path: Path) -> Path:
    """Fig. 3: the track with the reached part, the furthest point and the greedy trajectory."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(12, 8.5))
    _draw_walls(ax, track)
    reach = _furthest_arc_length(run)
    goal = float(getattr(track, "goal_s", track.length))
    if reach is not None:
        reach = min(reach, goal)
        s = np.linspace(0.0, goal, max(200, int(goal)))
        on = s <= reach
        xy = track.point_at(s)
        ax.plot(*xy[on].T, color=_REACHED, lw=4.0, alpha=0.6, label=f"reached: {reach:.0f} m")
        ax.plot(*xy[~on].T, color=_NOT_REACHED, lw=1.2, alpha=0.8, label="not reached")
        far = track.point_at(reach)
        ax.plot(*far, "X", color="k", ms=10, label=f"furthest point ({far[0]:.0f}, {far[1]:.0f})")
    if run.trajectory is not None and {"x", "y"} <= set(run.trajectory):
        x, y = run.trajectory["x"], run.trajectory["y"]
        c = run.trajectory.get("arc_length", np.arange(x.size, dtype=float))
        sc = ax.scatter(x, y, c=c, s=1, cmap="viridis", zorder=3, label="best greedy trajectory")
        fig.colorbar(sc, ax=ax, shrink=0.5, location="bottom", label="arc length (m)")
    _draw_start_goal(ax, track)
    ax.set_title(f"{run.label} — {run.name}: distance reached on track {track.name!r}")
    _finish_map(ax)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_figure(fig, path)


def plot_track_map(track, path: str | os.PathLike, marks_every: float = 500.0) -> Path:
    """Draw a track alone: walls, checkpoints, start, goal and arc-length marks.

    Args:
        track: a :class:`mjdrive.centerline.Track` (or a name/CSV path for ``load_track``).
        path: output PNG.
        marks_every: spacing (m) of the arc-length marks along the centerline (0: none).

    Returns:
        The written path.
    """
    if isinstance(track, str | os.PathLike):
        from mjdrive.centerline import load_track

        track = load_track(track)
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(12, 8.5))
    _draw_walls(ax, track)
    cps = np.asarray(track.checkpoints)
    ax.plot(*cps.T, ".", color="tab:blue", ms=2.5, label=f"{len(cps)} checkpoints")
    goal = float(getattr(track, "goal_s", track.length))
    if marks_every and marks_every > 0:
        for s in np.arange(marks_every, goal, marks_every):
            p = track.point_at(s)
            yaw = float(track.heading_at(s)) if hasattr(track, "heading_at") else 0.0
            n = np.array([-math.sin(yaw), math.cos(yaw)])
            half = track.width / 2
            ax.plot(*np.stack([p - n * half * 1.6, p + n * half * 1.6]).T, color="k", lw=1.0)
            ax.annotate(
                f"{s:.0f}",
                p + n * half * 2.2,
                fontsize=6,
                ha="center",
                va="center",
                bbox={"boxstyle": "round,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.7},
            )
    _draw_start_goal(ax, track)
    ax.set_title(
        f"track {track.name!r}: loop {track.length:.0f} m, start to goal {goal:.0f} m, "
        f"width {track.width:.1f} m (marks every {marks_every:.0f} m)"
    )
    _finish_map(ax)
    ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8)
    return save_figure(fig, Path(path))


def _draw_walls(ax, track) -> None:
    for wall in (track.left_wall, track.right_wall):
        closed = np.vstack([wall, wall[:1]])
        ax.plot(*closed.T, color="0.25", lw=0.5)


def _draw_start_goal(ax, track) -> None:
    ax.plot(
        *track.start_xy,
        "o",
        color="tab:green",
        ms=9,
        mec="k",
        zorder=5,
        label=f"start ({track.start_xy[0]:.0f}, {track.start_xy[1]:.0f})",
    )
    ax.plot(
        *track.goal_xy,
        "o",
        color="tab:red",
        ms=9,
        mec="k",
        zorder=5,
        label=f"goal ({track.goal_xy[0]:.0f}, {track.goal_xy[1]:.0f})",
    )


def _finish_map(ax) -> None:
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.2)
