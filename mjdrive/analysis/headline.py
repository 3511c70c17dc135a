"""The headline figure of a study: greedy fixed-start distance against env steps, per protocol.

    python -m mjdrive.analysis.headline docs/results/latest \\
        --out docs/results/latest/figs/headline.png

It reads a study's ``summary.json`` (``mjdrive-reproduce`` writes it; a folder holding one
works too), not the run folders: ``statistics.curve`` is, per protocol, the IQM over the seeds
(rliable's interquartile mean: the mean of the middle half, with 5 seeds the middle 3) of each
run's best greedy distance so far, driven from the fixed start by the trainer's evaluations,
at 20 env-step points, with its stratified-bootstrap 95 % interval (docs/REPRODUCE.md,
"Statistics"). That is the evaluation the headline counts for both protocols, whatever the
protocol trained from; the distance per training episode (``distance.png``) is not, since a
dynamic-start episode begins anywhere on the track.

The curve ends where the shortest run that did not complete the track ended; a run that
completed the track (and then stopped) keeps the whole track's distance, which a best-so-far
distance cannot exceed. Matplotlib runs on the Agg backend; nothing here imports torch or
MuJoCo.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Headline", "headline_data", "load_summary", "main", "plot_headline"]

#: The protocols' colours, as in ``mjdrive-plot``'s figures.
COLORS = {"fixed": "tab:orange", "dynamic": "tab:blue"}
#: Protocols in the legend's order (others follow, sorted).
ORDER = ("dynamic", "fixed")


@dataclass
class Headline:
    """The figure and exactly what it plots.

    Attributes:
        env_steps: the curve's env-step points.
        center: protocol -> IQM over seeds of the best greedy distance so far (m), per point.
        low, high: protocol -> the 95 % stratified-bootstrap interval of that IQM, per point.
        seeds: protocol -> the number of runs in the curve.
        run_env_steps: protocol -> each run's total env steps (where each run stopped).
        run_completed: protocol -> whether each run completed the track in an evaluation.
        track_length_m: the start-to-goal arc (the dashed line), or None.
        figure: the matplotlib figure; ``axes`` its one axes.
    """

    env_steps: np.ndarray
    center: dict[str, np.ndarray]
    low: dict[str, np.ndarray]
    high: dict[str, np.ndarray]
    seeds: dict[str, int]
    run_env_steps: dict[str, list[float]]
    run_completed: dict[str, list[bool]]
    track_length_m: float | None
    figure: Any = None
    axes: Any = None


def load_summary(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A study's summary: ``path`` is a ``summary.json`` or a folder holding one.

    Raises:
        FileNotFoundError: no summary.json there.
        ValueError: the file is not a JSON object.
    """
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    if not p.is_file():
        raise FileNotFoundError(
            f"{p}: no summary.json (give a study's summary.json, or the folder "
            "mjdrive-reproduce --publish wrote, e.g. docs/results/latest)"
        )
    data = json.loads(p.read_text(encoding="utf-8"))
    if not isinstance(data, dict):
        raise ValueError(f"{p}: not a study summary (a JSON object)")
    return data


def headline_data(summary: dict[str, Any]) -> Headline:
    """What the headline figure plots, read from a study summary (no figure drawn).

    Raises:
        ValueError: the summary has no ``statistics.curve`` (a summary written without rliable,
            or by an mjdrive before the curve), or a protocol's lists do not match the points.
    """
    curve = (summary.get("statistics") or {}).get("curve") or {}
    if not curve or "env_steps" not in curve:
        raise ValueError(
            "the summary has no statistics.curve (the IQM of the best greedy distance against "
            "env steps); re-aggregate the study with rliable installed: pip install "
            '"mjdrive[stats]", then mjdrive-reproduce --out OUT --aggregate-only'
        )
    steps = np.asarray(curve["env_steps"], dtype=float)
    protocols = sorted(
        (p for p in curve if p != "env_steps"),
        key=lambda p: (ORDER.index(p) if p in ORDER else len(ORDER), p),
    )
    if not protocols:
        raise ValueError("the summary's statistics.curve has no protocol")
    center, low, high = {}, {}, {}
    for p in protocols:
        try:
            vals = [np.asarray(curve[p][k], dtype=float) for k in ("iqm", "ci_low", "ci_high")]
        except (KeyError, TypeError) as exc:
            raise ValueError(
                f"statistics.curve[{p!r}] needs iqm, ci_low and ci_high lists"
            ) from exc
        if any(v.shape != steps.shape for v in vals):
            raise ValueError(
                f"statistics.curve[{p!r}]: {[v.size for v in vals]} values for "
                f"{steps.size} env-step points"
            )
        center[p], low[p], high[p] = vals
    runs = [r for r in summary.get("runs") or [] if r.get("max_distance") is not None]
    run_steps = {
        p: [float(r.get("env_steps") or 0) for r in runs if r.get("protocol") == p]
        for p in protocols
    }
    run_done = {
        p: [bool(r.get("traversals")) for r in runs if r.get("protocol") == p] for p in protocols
    }
    length = summary.get("track_length_m")
    return Headline(
        env_steps=steps,
        center=center,
        low=low,
        high=high,
        seeds={p: len(v) for p, v in run_steps.items()},
        run_env_steps=run_steps,
        run_completed=run_done,
        track_length_m=float(length) if length else None,
    )


def plot_headline(
    summary: dict[str, Any], out: str | os.PathLike[str] | None = None, dpi: int = 150
) -> Headline:
    """Draw the headline figure (and write it to ``out`` when given).

    One line per protocol, the IQM over seeds of the best greedy distance from the fixed start
    so far, against env steps (millions), with its 95 % bootstrap band; the dashed line is the
    whole track. The lines are labelled ``"<protocol> start (n seeds)"`` and carry the
    protocol's name as their ``gid``.

    Returns:
        :class:`Headline` with the figure and the plotted numbers.
    """
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    h = headline_data(summary)
    fig, ax = plt.subplots(figsize=(7.0, 4.2))
    x = h.env_steps / 1e6
    for p in h.center:
        color = COLORS.get(p)
        n = h.seeds.get(p, 0)
        label = f"{p} start" + (f" ({n} seeds)" if n else "")
        (line,) = ax.plot(x, h.center[p], marker="o", ms=3.5, lw=2, color=color, label=label)
        line.set_gid(p)
        band = ax.fill_between(x, h.low[p], h.high[p], color=line.get_color(), alpha=0.2, lw=0)
        band.set_gid(f"{p} band")
    if h.track_length_m:
        track = ax.axhline(h.track_length_m, ls="--", lw=1, color="0.3")
        track.set_gid("track")
        ax.annotate(
            "the whole track, " + f"{h.track_length_m:,.1f} m".replace(",", " "),
            (x[-1] if x.size else 0.0, h.track_length_m),
            xytext=(0, -12),
            textcoords="offset points",
            ha="right",
            fontsize=8,
            color="0.3",
        )
    ends = h.run_env_steps.get("dynamic") or []
    if "dynamic" in h.center and ends and x.size and max(ends) < h.env_steps[-1]:
        # past here the dynamic line is the best-so-far of runs that had stopped
        ax.axvline(max(ends) / 1e6, ls=":", lw=1, color=COLORS["dynamic"])
        done = all(h.run_completed.get("dynamic") or [False])
        ax.annotate(
            f"the dynamic runs stopped at\n{min(ends) / 1e6:.2f}-{max(ends) / 1e6:.2f} M env steps"
            + (",\neach having completed the track" if done else ""),
            (max(ends) / 1e6, 0.5 * float(np.nanmax(h.center["dynamic"]))),
            xytext=(5, 0),
            textcoords="offset points",
            fontsize=8,
            color=COLORS["dynamic"],
        )
    ax.set_xlabel("env steps (millions)")
    ax.set_ylabel("best greedy distance so far (m)")
    ax.set_title("Greedy evaluation from the fixed start: IQM over seeds, 95 % bootstrap CI")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(loc="center right")
    fig.tight_layout()
    h.figure, h.axes = fig, ax
    if out is not None:
        path = Path(out)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=dpi)
    return h


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m mjdrive.analysis.headline SUMMARY --out PNG``; exits 2 on a bad input."""
    parser = argparse.ArgumentParser(
        prog="python -m mjdrive.analysis.headline", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("summary", help="a study's summary.json, or the folder holding it")
    parser.add_argument(
        "--out", default="headline.png", help="the PNG to write (default: headline.png)"
    )
    parser.add_argument("--dpi", type=int, default=150, help="resolution (default 150)")
    args = parser.parse_args(argv)
    try:
        h = plot_headline(load_summary(args.summary), args.out, dpi=args.dpi)
    except (FileNotFoundError, ValueError) as exc:
        parser.error(str(exc))
    import matplotlib.pyplot as plt

    plt.close(h.figure)
    for p in h.center:
        print(
            f"{p}: {h.seeds.get(p, 0)} seeds, IQM best greedy distance "
            f"{h.center[p][0]:.0f} m at {h.env_steps[0] / 1e6:.2f} M env steps -> "
            f"{h.center[p][-1]:.0f} m at {h.env_steps[-1] / 1e6:.2f} M"
        )
    print(args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
