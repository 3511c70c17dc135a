"""The paper's figures from run folders: ``mjdrive-plot runs/A [runs/B ...] -o figs/``.

Reads each run folder's ``config.json``, ``metrics.csv``, ``eval.csv`` and (optional)
``eval_trajectory_best.npz`` (columns in ``docs/ARCHITECTURE.md``) and writes PNGs:

- ``distance.png`` (Fig. 4/5): distance per episode and its moving average, one curve per
  run, labelled by start protocol;
- ``epsilon.png`` (Fig. 2): exploration rate vs episode;
- ``completion_time.png`` (Fig. 6): greedy completion time (min) vs episode, from the first
  full traversal on (a note says so when there is none yet);
- ``track_map_<run>.png`` (Fig. 3): track walls, the part reached (red) and not reached
  (purple), the furthest point and the best greedy trajectory coloured by progress.

:func:`plot_track_map` draws a track alone (walls, checkpoints, start, goal, arc-length marks);
``mjdrive.centerline`` uses it for ``docs/track_<name>.png``. Matplotlib runs on the Agg backend:
no display needed. Nothing here imports torch or MuJoCo.

Why one module of ~480 lines: the figures share one run reader, colours, labels and the
track drawing, and ``mjdrive-plot`` writes them all.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.run_folder import CONFIG, EVAL, METRICS, is_run_dir, read_columns

__all__ = ["Run", "load_run", "main", "moving_average", "plot_runs", "plot_track_map"]

#: Default moving-average window (episodes); shortened for short runs.
DEFAULT_WINDOW = 100
_PROTOCOL_COLORS = {"fixed": "tab:orange", "dynamic": "tab:blue"}
_REACHED, _NOT_REACHED = "tab:red", "tab:purple"  # the paper's Fig. 3 segments


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


# ---------------------------------------------------------------------- reading runs
@dataclass
class Run:
    """One run folder's data; missing files give empty columns."""

    path: Path
    config: dict[str, Any] = field(default_factory=dict)
    metrics: dict[str, np.ndarray] = field(default_factory=dict)
    eval: dict[str, np.ndarray] = field(default_factory=dict)
    trajectory: dict[str, np.ndarray] | None = None

    @property
    def name(self) -> str:
        return str(self.config.get("name") or self.path.name)

    @property
    def protocol(self) -> str:
        """``"fixed"``/``"dynamic"`` from the config (``start`` or the task name)."""
        start = self.config.get("start") or self.config.get("task") or ""
        return str(start).removesuffix("_start") or "unknown"

    @property
    def label(self) -> str:
        return f"{self.protocol} start"


def load_run(path: str | os.PathLike) -> Run:
    """Read one run folder.

    Args:
        path: ``runs/<name>/`` with ``config.json``, ``metrics.csv``, ``eval.csv`` and
            optionally ``eval_trajectory_best.npz``.

    Returns:
        A :class:`Run`.

    Raises:
        FileNotFoundError: the folder does not exist or holds no run (neither config.json nor
            metrics.csv); the message says what was looked for and lists run folders found
            one level down (a runs/ folder given instead of runs/<name>).
    """
    path = Path(path)
    if not path.is_dir():
        raise FileNotFoundError(f"run folder {str(path)!r} does not exist")
    if not is_run_dir(path):
        inside = sorted(p.name for p in path.iterdir() if is_run_dir(p))
        hint = (
            f"; it holds the run folders {inside[:5]}{' ...' if len(inside) > 5 else ''}: "
            f"pass those, e.g. {str(path / inside[0])!r}"
            if inside
            else "; pass a folder written by mjdrive-train (runs/<name>)"
        )
        raise FileNotFoundError(
            f"{str(path)!r} holds no run: looked for {CONFIG} or {METRICS} (and {EVAL}) in it"
            + hint
        )
    config = {}
    if (path / "config.json").exists():
        config = json.loads((path / "config.json").read_text(encoding="utf-8"))
    trajectory = None
    npz = path / "eval_trajectory_best.npz"
    if npz.exists():
        with np.load(npz) as z:
            trajectory = {k: np.asarray(z[k], dtype=float) for k in z.files}
    return Run(
        path=path,
        config=config,
        metrics=read_columns(path / "metrics.csv"),
        eval=read_columns(path / "eval.csv"),
        trajectory=trajectory,
    )


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average; the first ``window - 1`` points average what exists so far."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return values
    window = max(1, min(int(window), values.size))
    csum = np.cumsum(np.insert(np.nan_to_num(values), 0, 0.0))
    n = np.arange(1, values.size + 1)
    lo = np.maximum(0, n - window)
    return (csum[n] - csum[lo]) / (n - lo)


def _labels(runs: Sequence[Run]) -> list[str]:
    """Protocol labels, disambiguated by seed (or run name) when protocols repeat."""
    base = [r.label for r in runs]
    labels = list(base)
    for i, run in enumerate(runs):
        if base.count(run.label) > 1:
            seeds = [r.config.get("seed") for r in runs if r.label == run.label]
            seed = run.config.get("seed")
            unique = seed is not None and seeds.count(seed) == 1
            labels[i] = f"{run.label} (seed {seed})" if unique else f"{run.label} ({run.name})"
    return labels


def _color(run: Run, i: int, n_same: int) -> Any:
    base = _PROTOCOL_COLORS.get(run.protocol)
    return base if base is not None and n_same == 1 else f"C{i % 10}"


def _load_track(name: str | None):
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


# ---------------------------------------------------------------------- figures
def plot_distance(
    runs: Sequence[Run], path: Path, window: int = DEFAULT_WINDOW, goal: float | None = None
) -> Path:
    """Fig. 4/5: distance travelled per training episode with its moving average."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 5))
    labels = _labels(runs)
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ep, dist = run.metrics.get("episode"), run.metrics.get("distance")
        if ep is None or dist is None or ep.size == 0:
            continue
        color = _color(run, i, sum(r.protocol == run.protocol for r in runs))
        w = max(1, min(window, ep.size // 5 or 1))
        ax.plot(ep, dist, color=color, alpha=0.2, lw=0.6)
        ax.plot(
            ep, moving_average(dist, w), color=color, lw=1.8, label=f"{label}, {w}-episode mean"
        )
    if goal:
        ax.axhline(goal, color="k", ls="--", lw=0.8, label=f"full traversal ({goal:.0f} m)")
    ax.set_xlabel("episode")
    ax.set_ylabel("distance travelled along the centerline (m)")
    ax.set_title("Learning curve: distance per episode")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8)
    else:
        _note(ax, "no metrics.csv rows yet")
    return _save(fig, path)


def plot_epsilon(runs: Sequence[Run], path: Path) -> Path:
    """Fig. 2: the exploration rate of eq. 9 against the episode."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    labels = _labels(runs)
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ep, eps = run.metrics.get("episode"), run.metrics.get("epsilon")
        if ep is None or eps is None or ep.size == 0:
            continue
        color = _color(run, i, sum(r.protocol == run.protocol for r in runs))
        ax.plot(ep, eps, color=color, lw=1.5, label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel("exploration rate ε")
    ax.set_ylim(-0.02, 1.05)
    ax.set_title("ε-greedy schedule")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:
        _note(ax, "no metrics.csv rows yet")
    return _save(fig, path)


def plot_completion_time(runs: Sequence[Run], path: Path) -> Path:
    """Fig. 6: greedy completion time (min) against the episode, after the first traversal."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    labels = _labels(runs)
    notes = []
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ep = run.eval.get("episode")
        done = run.eval.get("completed")
        minutes = run.eval.get("completion_time_min")
        if ep is None or done is None or minutes is None:
            notes.append(f"{label}: no eval.csv")
            continue
        ok = (done > 0.5) & np.isfinite(minutes)
        if not ok.any():
            best = (
                np.nanmax(run.eval["distance"])
                if run.eval.get("distance", np.empty(0)).size
                else 0.0
            )
            notes.append(f"{label}: no full traversal yet (best greedy distance {best:.0f} m)")
            continue
        color = _color(run, i, sum(r.protocol == run.protocol for r in runs))
        first = int(np.argmax(ok))
        ax.plot(
            ep[ok],
            minutes[ok],
            "o-",
            ms=3,
            color=color,
            lw=1.2,
            label=f"{label}: first traversal at episode {ep[first]:.0f}, {minutes[first]:.1f} min",
        )
    ax.set_xlabel("episode")
    ax.set_ylabel("completion time (min of simulated time)")
    ax.set_title("Track completion time (greedy, fixed start)")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    if notes:
        _note(ax, "\n".join(notes))
    return _save(fig, path)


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
    plt = _pyplot()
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
    return _save(fig, path)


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
    plt = _pyplot()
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
    return _save(fig, Path(path))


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


def _note(ax, text: str) -> None:
    """A boxed note: centred on an empty axis, in the lower-left corner otherwise."""
    empty = not ax.get_legend_handles_labels()[0]
    xy, ha, va = ((0.5, 0.5), "center", "center") if empty else ((0.02, 0.04), "left", "bottom")
    ax.text(
        *xy,
        text,
        transform=ax.transAxes,
        ha=ha,
        va=va,
        fontsize=9,
        bbox={"boxstyle": "round", "fc": "lightyellow", "ec": "0.5"},
    )


def _save(fig, path: Path) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path


def plot_runs(
    run_dirs: Sequence[str | os.PathLike],
    out_dir: str | os.PathLike = "figs",
    window: int = DEFAULT_WINDOW,
    track: str | None = None,
) -> list[Path]:
    """Write every figure for these runs.

    Args:
        run_dirs: run folders.
        out_dir: output folder (created).
        window: moving-average window in episodes.
        track: track for the map (default: each run's ``config["track"]``).

    Returns:
        The written PNG paths.
    """
    runs = [load_run(d) for d in run_dirs]
    out = Path(out_dir)
    tracks = {}
    for run in runs:
        name = track or run.config.get("track")
        if name and name not in tracks:
            tracks[name] = _load_track(name)
    goals = {float(t.goal_s) for t in tracks.values() if t is not None}
    written = [
        plot_distance(runs, out / "distance.png", window, goals.pop() if len(goals) == 1 else None),
        plot_epsilon(runs, out / "epsilon.png"),
        plot_completion_time(runs, out / "completion_time.png"),
    ]
    for run in runs:
        t = tracks.get(track or run.config.get("track"))
        if t is not None:
            written.append(plot_run_map(run, t, out / f"track_map_{run.path.name}.png"))
    return written


def main(argv: Sequence[str] | None = None) -> None:
    """``mjdrive-plot runs/A [runs/B ...] -o figs/``.

    Exits 2 (argparse's usage error), writing no figure, when a folder does not exist or holds
    no run; the message says what it looked for.
    """
    parser = argparse.ArgumentParser(prog="mjdrive-plot", description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="run folders (runs/<name>)")
    parser.add_argument("-o", "--out", default="figs", help="output folder (default: figs)")
    parser.add_argument(
        "--window",
        type=int,
        default=DEFAULT_WINDOW,
        help=f"moving-average window in episodes (default {DEFAULT_WINDOW})",
    )
    parser.add_argument(
        "--track", default=None, help="track for the map (default: each run's config 'track')"
    )
    args = parser.parse_args(argv)
    try:
        written = plot_runs(args.runs, args.out, args.window, args.track)
    except FileNotFoundError as err:
        parser.error(str(err))
    for p in written:
        print(p)


if __name__ == "__main__":
    main()
