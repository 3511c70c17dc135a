"""The training curves of ``mjdrive-plot``, one figure for all the runs given: the distance
per episode (Fig. 4/5, ``distance.png``), the exploration rate (Fig. 2, ``epsilon.png``) and
the greedy completion time (Fig. 6, ``completion_time.png``). Runs are coloured and labelled
by start protocol (by seed or name when a protocol repeats).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.analysis.plot_common import Run, moving_average, note, pyplot, save_figure

__all__ = [
    "DEFAULT_WINDOW",
    "run_labels",
    "run_color",
    "plot_distance",
    "plot_epsilon",
    "plot_completion_time",
]

#: Default moving-average window (episodes); shortened for short runs.
DEFAULT_WINDOW = 100
PROTOCOL_COLORS = {"fixed": "tab:orange", "dynamic": "tab:blue"}


def run_labels(runs: Sequence[Run]) -> list[str]:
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


def run_color(run: Run, i: int, n_same: int) -> Any:
    """The protocol's colour when the run is its only one, else the ``i``-th of the cycle."""
    base = PROTOCOL_COLORS.get(run.protocol)
    return base if base is not None and n_same == 1 else f"C{i % 10}"


def plot_distance(
    runs: Sequence[Run], path: Path, window: int = DEFAULT_WINDOW, goal: float | None = None
) -> Path:
    """Fig. 4/5: distance travelled per training episode with its moving average."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 5))
    labels = run_labels(runs)
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ep, dist = run.metrics.get("episode"), run.metrics.get("distance")
        if ep is None or dist is None or ep.size == 0:
            continue
        color = run_color(run, i, sum(r.protocol == run.protocol for r in runs))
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
        note(ax, "no metrics.csv rows yet")
    return save_figure(fig, path)


def plot_epsilon(runs: Sequence[Run], path: Path) -> Path:
    """Fig. 2: the exploration rate of eq. 9 against the episode."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    labels = run_labels(runs)
    for i, (run, label) in enumerate(zip(runs, labels, strict=True)):
        ep, eps = run.metrics.get("episode"), run.metrics.get("epsilon")
        if ep is None or eps is None or ep.size == 0:
            continue
        color = run_color(run, i, sum(r.protocol == run.protocol for r in runs))
        ax.plot(ep, eps, color=color, lw=1.5, label=label)
    ax.set_xlabel("episode")
    ax.set_ylabel("exploration rate ε")
    ax.set_ylim(-0.02, 1.05)
    ax.set_title("ε-greedy schedule")
    ax.grid(alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=8)
    else:
        note(ax, "no metrics.csv rows yet")
    return save_figure(fig, path)


def plot_completion_time(runs: Sequence[Run], path: Path) -> Path:
    """Fig. 6: greedy completion time (min) against the episode, after the first traversal."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    labels = run_labels(runs)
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
        color = run_color(run, i, sum(r.protocol == run.protocol for r in runs))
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
        note(ax, "\n".join(notes))
    return save_figure(fig, path)
