"""The generalisation curve of the procgen study: completion against training tracks.

    python -m mjdrive.analysis.procgen_curve results/procgen/summary.json -o curve.png

From the ``summary.json`` that ``mjdrive-reproduce --preset procgen`` writes: per count of
training tracks (log axis), the IQM over seeds of the completion rate on the unseen test
tracks and on the training tracks, each with its 95 % interval, the gap between them shaded,
and the paper track's completion.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from mjdrive.analysis.plot_common import pyplot

__all__ = ["plot_generalization_curve"]

#: (summary key, label, colour, marker) of each curve.
CURVES = (
    ("train_completion", "training tracks", "tab:blue", "o"),
    ("test_completion", "unseen test tracks", "tab:orange", "s"),
    ("paper_completion", "the shipped paper track", "tab:gray", "^"),
)


def plot_generalization_curve(summary: dict, path: Path) -> Path:
    """Draw the curve of a procgen study's ``summary`` into ``path`` (PNG); returns it.

    Raises:
        ValueError: the summary has no cell with evaluated runs.
    """
    cells = [c for c in summary["cells"].values() if c.get("test_completion")]
    if not cells:
        raise ValueError("no cell of the summary has an evaluated run: nothing to draw")
    cells.sort(key=lambda c: c["num_tracks"])
    xs = [c["num_tracks"] for c in cells]
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 4.0))
    lines = {}
    for key, label, colour, marker in CURVES:
        pts = [(c["num_tracks"], c[key]) for c in cells if c.get(key)]
        if not pts:
            continue
        x = [p[0] for p in pts]
        y = [100 * a["iqm"] for _, a in pts]
        err = [
            [100 * (a["iqm"] - a["iqm_ci_low"]) for _, a in pts],
            [100 * (a["iqm_ci_high"] - a["iqm"]) for _, a in pts],
        ]
        ax.errorbar(x, y, yerr=err, color=colour, marker=marker, capsize=3, label=label)
        lines[key] = dict(zip(x, y, strict=True))
    if "train_completion" in lines and "test_completion" in lines:
        both = [x for x in xs if x in lines["train_completion"] and x in lines["test_completion"]]
        ax.fill_between(
            both,
            [lines["test_completion"][x] for x in both],
            [lines["train_completion"][x] for x in both],
            color="tab:red",
            alpha=0.15,
            label="generalisation gap",
        )
    ax.set_xscale("log")
    ax.set_xticks(xs, [str(x) for x in xs])
    ax.set_ylim(-5, 105)
    ax.set_xlabel("training tracks")
    ax.set_ylabel("completion from the fixed start (%)")
    budget = summary.get("budget_env_steps")
    seeds = summary.get("settings", {}).get("seeds", "?")
    ax.set_title(f"IQM over {seeds} seeds, 95 % CI; {budget} env steps per run", fontsize=9)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv: list[str] | None = None) -> None:
    """Draw the curve of a procgen study's summary.json."""
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("summary", help="summary.json of mjdrive-reproduce --preset procgen")
    p.add_argument("-o", "--out", default=None, help="PNG (default: figs/ beside the summary)")
    args = p.parse_args(argv)
    src = Path(args.summary)
    summary = json.loads(src.read_text(encoding="utf-8"))
    out = Path(args.out) if args.out else src.parent / "figs" / "procgen_generalization.png"
    print(plot_generalization_curve(summary, out))


if __name__ == "__main__":
    main()
