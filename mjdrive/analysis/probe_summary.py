"""Compare training runs side by side from their run folders (metrics.csv, eval.csv).

For each run: the mean training-episode distance in consecutive wall-time windows (with the
dynamic start these episodes begin all along the track, so this is the less noisy learning
signal), the best greedy fixed-start distance reached by each window's end, and the median
greedy distance of the window's evaluations (one long drive sets the best for good; the
median says whether the policy keeps driving that far, or has stopped getting further).

    python -m mjdrive.analysis.probe_summary runs/a runs/b --window 150 --until 900
    python -m mjdrive.analysis.probe_summary runs/a runs/b --by env_steps --window 250000 \
        --until 1500000

Windows of env steps compare runs fairly when they ran at different speeds (wall time also
depends on what else the machine was doing). The fourth line per run counts the greedy
evaluations of at least 1 000 m in each window, the fifth the mean speed of the training
episodes (their distance over their sim time: how fast the car drives, crashes included),
the sixth how many greedy evaluations completed the track, the seventh the fastest lap among
them (sim min); with ``--eval-starts`` two more lines: the median of the starts completed
per evaluation, and how many evaluations completed the fixed start and every start. The last
line sums up the run, its greedy evaluations included (how many, their median, how many
completed the track), then how many training episodes began near the fixed start
(``--near-start`` m) and, after the first greedy traversal, how many episodes ran, how far and
at what wall-time cost each (the fine-tuning phase).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjdrive.run_folder import read_columns, read_config

DASH = "     -"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders (runs/<name>)")
    p.add_argument("--window", type=float, default=150.0, help="window length, s")
    p.add_argument("--until", type=float, default=900.0, help="last window end, s")
    p.add_argument(
        "--by",
        choices=("wall_time", "env_steps"),
        default="wall_time",
        help="what the windows measure: wall time (s, default) or env steps",
    )
    p.add_argument(
        "--near-start",
        type=float,
        default=25.0,
        help="arc length (m) counted as 'near the fixed start' (default 25)",
    )
    return p


def main(argv: list[str] | None = None) -> None:
    a = _parser().parse_args(argv)
    ends = np.arange(a.window, a.until + 1e-9, a.window)
    head = " ".join(f"{e:>6.0f}" for e in ends)
    unit = "wall time (s)" if a.by == "wall_time" else "env steps"
    print(f"{unit + ' at window end:':<45}{head}")
    for run in a.runs:
        m, e = read_columns(run / "metrics.csv"), read_columns(run / "eval.csv")
        if not m:
            print(f"{run.name}: no episodes yet")
            continue
        n_starts = _eval_starts(run) if e and "starts_completed" in e else 0
        rows = _window_rows(m, e, ends, a.window, a.by, n_starts)
        label = str(run) if [r.name for r in a.runs].count(run.name) > 1 else run.name
        print(f"{label}\n{'':>20}  mean training distance (m): {' '.join(rows['means'])}")
        for key, text in (
            ("best", "best greedy distance (m):   "),
            ("median", "median greedy distance (m): "),
            ("long", "greedy evals >= 1000 m:     "),
            ("speed", "mean training speed (m/s):  "),
            ("full", "greedy evals completed:     "),
            ("lap", "fastest lap (sim min):      "),
        ):
            print(f"{'':>20}  {text}{' '.join(rows[key])}")
        if n_starts:
            print(f"{'':>20}  starts completed (median):  {' '.join(rows['starts'])}")
            label = f"evals completing all {n_starts + 1}:"
            print(f"{'':>20}  {label:<28}{' '.join(rows['every'])}")
        _print_totals(m, e, a.near_start)


def _window_rows(
    m: dict, e: dict, ends: np.ndarray, window: float, by: str, n_starts: int
) -> dict[str, list[str]]:
    """The cells of each line of one run, one per window ending at each of ``ends``."""
    rows: dict[str, list[str]] = {
        k: []
        for k in ("means", "best", "median", "long", "speed", "full", "lap", "starts", "every")
    }
    for t in ends:
        sel = (m[by] > t - window) & (m[by] <= t)
        rows["means"].append(f"{m['distance'][sel].mean():6.0f}" if sel.any() else DASH)
        done = e[by] <= t if e else np.zeros(0, bool)
        rows["best"].append(f"{e['distance'][done].max():6.0f}" if done.any() else DASH)
        win = (e[by] > t - window) & done if e else np.zeros(0, bool)
        rows["median"].append(f"{np.median(e['distance'][win]):6.0f}" if win.any() else DASH)
        rows["long"].append(f"{int((e['distance'][win] >= 1000).sum()):6d}" if win.any() else DASH)
        rows["full"].append(f"{int(e['completed'][win].sum()):6d}" if win.any() else DASH)
        laps = e["completion_time_min"][win & (e["completed"] > 0.5)] if e else []
        rows["lap"].append(f"{np.min(laps):6.2f}" if len(laps) else DASH)
        if n_starts:
            k = e["starts_completed"][win]
            rows["starts"].append(f"{np.median(k):6.1f}" if win.any() else DASH)
            all_done = (e["completed"][win] > 0.5) & (k >= n_starts)
            rows["every"].append(f"{int(all_done.sum()):6d}" if win.any() else DASH)
        sim = m["sim_time"][sel].sum() if sel.any() else 0.0
        rows["speed"].append(f"{m['distance'][sel].sum() / sim:6.2f}" if sim > 0 else DASH)
    return rows


def _print_totals(m: dict, e: dict, near_start: float) -> None:
    """The run's summing-up lines: its totals, the episodes begun near the fixed start, and
    the episodes after the first greedy traversal."""
    last = int(m["episode"][-1]), int(m["env_steps"][-1]), float(m["wall_time"][-1])
    evals = (
        f", {len(e['distance'])} greedy evals (median {np.median(e['distance']):.0f} m,"
        f" {int(e['completed'].sum())} completed)"
        if e
        else ", no greedy evals"
    )
    print(f"{'':>20}  {last[0]} episodes, {last[1]} env steps, {last[2]:.0f} s{evals}")
    if "start_arc_length" in m:
        near = int((m["start_arc_length"] < near_start).sum())
        print(
            f"{'':>20}  training episodes that began within {near_start:g} m of the "
            f"fixed start: {near} ({near / len(m['episode']):.2%})"
        )
    if e and (e["completed"] > 0.5).any():
        first = e["episode"][np.argmax(e["completed"] > 0.5)]
        ft = m["episode"] > first
        if ft.any():
            i0 = int(np.argmax(ft))
            wall = m["wall_time"][-1] - (m["wall_time"][i0 - 1] if i0 else 0.0)
            print(
                f"{'':>20}  after the first traversal (episode {first:.0f}): "
                f"{int(ft.sum())} episodes, mean distance "
                f"{m['distance'][ft].mean():.0f} m, {wall / ft.sum():.1f} s of wall "
                f"time each"
            )


def _eval_starts(run: Path) -> int:
    """The run's ``--eval-starts`` (config.json), 0 if unknown."""
    try:
        return int(read_config(run).get("eval_starts") or 0)
    except (OSError, ValueError, TypeError):
        return 0


if __name__ == "__main__":
    main()
