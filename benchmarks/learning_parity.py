"""Learning parity: greedy distance against env steps, two variants of the trainer, seed by seed.

Reads two study folders trained with the same settings but one: ``--mode`` (async vs sync,
docs/TRAINING.md "Learning parity" has the commands) or a speed switch that changes the bits
of the update (the stock update vs the defaults, "Speed switches": ``--labels reference
defaults``). Prints, per variant and seed, the greedy fixed-start distance of the evaluations
in each env-step bin, the per-seed mean over the whole run, and the gap between the variants
against the spread between seeds. ``--figure PATH`` draws the curves; ``--json PATH`` writes
every number.

    python benchmarks/learning_parity.py results/parity/sync results/parity/async \\
        --bins 100000 200000 300000 400000 --figure docs/figs/learning_parity.png
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from mjdrive.run_folder import EVAL, read_columns


def load(folder: Path) -> dict[str, dict[str, np.ndarray]]:
    """``run name -> eval.csv columns`` of every run under ``folder/runs``."""
    runs = {}
    for run in sorted((folder / "runs").iterdir()):
        if (run / EVAL).is_file():
            cols = read_columns(run / EVAL)
            if len(cols.get("env_steps", [])):
                runs[run.name] = cols
    if not runs:
        raise SystemExit(f"learning_parity: no run with an {EVAL} under {folder}/runs")
    return runs


def binned(cols: dict[str, np.ndarray], edges: list[int]) -> list[float | None]:
    """Mean greedy distance of the evaluations in each ``(edges[k-1], edges[k]]`` bin."""
    steps, dist = cols["env_steps"], cols["distance"]
    out, lo = [], 0
    for hi in edges:
        m = (steps > lo) & (steps <= hi)
        out.append(float(dist[m].mean()) if m.any() else None)
        lo = hi
    return out


def summary(runs: dict, edges: list[int]) -> dict:
    """Per seed: bins, their mean (every bin weighs the same: an area under the curve per env
    step, not per evaluation, which early short episodes would crowd), the best distance."""
    per = {}
    for name, cols in runs.items():
        m = cols["env_steps"] <= edges[-1]
        bins = binned(cols, edges)
        per[name] = {
            "bins": bins,
            "mean": float(np.mean([b for b in bins if b is not None])),
            "max": float(cols["distance"][m].max()),
            "completed": int(np.nansum(cols["completed"][m])),
            "evals": int(m.sum()),
            "env_steps": int(cols["env_steps"][m].max()),
        }
    means = [p["mean"] for p in per.values()]
    return {
        "runs": per,
        "mean_of_seeds": float(np.mean(means)),
        "std_of_seeds": float(np.std(means, ddof=1)) if len(means) > 1 else 0.0,
    }


def figure(data: dict[str, dict], path: Path) -> None:
    """The greedy distance of every evaluation against env steps, a line per run."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    colors = dict(zip(data, ("tab:blue", "tab:orange"), strict=False))
    for mode, runs in data.items():
        for k, (name, cols) in enumerate(runs.items()):
            ax.plot(
                cols["env_steps"] / 1e3,
                cols["distance"],
                color=colors.get(mode),
                alpha=0.8,
                lw=1,
                ls=["-", "--", ":", "-."][k % 4],
                label=f"{mode} {name}",
            )
    ax.set_xlabel("env steps (thousands)")
    ax.set_ylabel("greedy distance from the fixed start (m)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a", type=Path, help="study folder of variant A (e.g. --mode sync)")
    p.add_argument("b", type=Path, help="the same with variant B (e.g. --mode async)")
    p.add_argument("--labels", nargs=2, default=["sync", "async"], metavar=("A", "B"),
                   help="names of the two variants (default: sync async)")  # fmt: skip
    p.add_argument("--bins", type=int, nargs="+", default=[100_000, 200_000, 300_000, 400_000])
    p.add_argument("--figure", type=Path, default=None)
    p.add_argument("--json", type=Path, default=None)
    args = p.parse_args(argv)
    edges = sorted(args.bins)
    la, lb = args.labels
    if la == lb:
        p.error(f"--labels must be two different names, got {la!r} twice")
    data = {la: load(args.a), lb: load(args.b)}
    res = {mode: summary(runs, edges) for mode, runs in data.items()}
    head = " ".join(f"{'<=' + format(e // 1000, 'd') + 'k':>8s}" for e in edges)
    print("greedy distance (m), mean of the evaluations in each env-step bin\n")
    print(f"{'variant':9s} {'run':12s} {head} {'bin mean':>9s} {'max':>7s} {'laps':>5s}")
    for mode, r in res.items():
        for name, s in r["runs"].items():
            cells = " ".join(f"{b:8.0f}" if b is not None else f"{'-':>8s}" for b in s["bins"])
            print(
                f"{mode:9s} {name:12s} {cells} {s['mean']:9.0f} {s['max']:7.0f} {s['completed']:5d}"
            )
    gap = res[lb]["mean_of_seeds"] - res[la]["mean_of_seeds"]
    spread = max(res[la]["std_of_seeds"], res[lb]["std_of_seeds"])
    print(
        f"\nbin mean over seeds: {la} {res[la]['mean_of_seeds']:.0f} +/- "
        f"{res[la]['std_of_seeds']:.0f} m, {lb} {res[lb]['mean_of_seeds']:.0f} +/- "
        f"{res[lb]['std_of_seeds']:.0f} m (std between seeds); {lb} - {la} = {gap:+.0f} m"
        f" = {gap / spread if spread else float('nan'):+.2f} x the larger seed std"
    )
    res["gap_m"], res["gap_over_seed_std"] = gap, (gap / spread if spread else None)
    if args.figure:
        figure(data, args.figure)
        print(f"wrote {args.figure}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n", encoding="utf-8")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
