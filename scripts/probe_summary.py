"""Compare training runs side by side from their run folders (metrics.csv, eval.csv).

For each run: the best greedy fixed-start distance reached by a given wall time, and the
mean training-episode distance in consecutive wall-time windows (with the dynamic start
these episodes begin all along the track, so this is the less noisy learning signal).

    python scripts/probe_summary.py runs/a runs/b --window 150 --until 900
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np


def _read(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    return {k: np.array([float(r[k]) if r[k] != "" else np.nan for r in rows])
            for k in rows[0]}


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders (runs/<name>)")
    p.add_argument("--window", type=float, default=150.0, help="window length, s")
    p.add_argument("--until", type=float, default=900.0, help="last window end, s")
    a = p.parse_args(argv)
    ends = np.arange(a.window, a.until + 1e-9, a.window)
    head = " ".join(f"{e:>6.0f}" for e in ends)
    print(f"wall time (s) at window end:                 {head}")
    for run in a.runs:
        m, e = _read(run / "metrics.csv"), _read(run / "eval.csv")
        if not m:
            print(f"{run.name}: no episodes yet")
            continue
        means, best = [], []
        for t in ends:
            sel = (m["wall_time"] > t - a.window) & (m["wall_time"] <= t)
            means.append(f"{m['distance'][sel].mean():6.0f}" if sel.any() else "     -")
            done = e["wall_time"] <= t if e else np.zeros(0, bool)
            best.append(f"{e['distance'][done].max():6.0f}" if done.any() else "     -")
        print(f"{run.name:>20}  mean training distance (m): {' '.join(means)}")
        print(f"{'':>20}  best greedy distance (m):   {' '.join(best)}")
        last = int(m["episode"][-1]), int(m["env_steps"][-1]), float(m["wall_time"][-1])
        print(f"{'':>20}  {last[0]} episodes, {last[1]} env steps, {last[2]:.0f} s")


if __name__ == "__main__":
    main()
