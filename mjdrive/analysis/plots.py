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

The figures live by family: :mod:`mjdrive.analysis.training_curves` (distance, epsilon,
completion time) and :mod:`mjdrive.analysis.track_maps` (the maps); what they share (the run
reader, the matplotlib plumbing) is :mod:`mjdrive.analysis.plot_common`. This module writes
them all; it also offers :class:`Run`, :func:`load_run`, :func:`moving_average` and
:func:`plot_track_map`, its public names before the split (``mjdrive.scene`` imports
``plot_track_map`` from here).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path

from mjdrive.analysis.plot_common import Run, load_run, moving_average
from mjdrive.analysis.track_maps import load_map_track, plot_run_map, plot_track_map
from mjdrive.analysis.training_curves import (
    DEFAULT_WINDOW,
    plot_completion_time,
    plot_distance,
    plot_epsilon,
)

__all__ = ["Run", "load_run", "main", "moving_average", "plot_runs", "plot_track_map"]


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
            tracks[name] = load_map_track(name)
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
