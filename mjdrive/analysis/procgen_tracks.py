"""A figure of procedural tracks: a row of generated tracks per difficulty, each with its
loop length, tightest radius and hairpins per km (docs/TRACKS.md, *Procedural tracks*).

    python -m mjdrive.analysis.procgen_tracks --out docs/figs/procgen_tracks.png

Draws tracks ``0 .. per_row - 1`` of the training split (``mjdrive.procedural_set``) at each
difficulty, the panels of a row at the same metres per inch (a 50 m bar in its first panel).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from mjdrive import procedural
from mjdrive.analysis.plot_common import pyplot
from mjdrive.procedural_set import TrackSet
from mjdrive.track_stats import track_stats

__all__ = ["plot_procgen_tracks"]


def plot_procgen_tracks(
    path: Path,
    difficulties=("easy", "hard"),
    per_row: int = 6,
    length: float = procedural.DEFAULT_LENGTH,
    split: str = "train",
    dpi: int = 80,
) -> Path:
    """Draws ``per_row`` tracks of each difficulty into ``path`` (a PNG); returns it."""
    plt = pyplot()
    rows = [TrackSet(split, per_row, length=length, difficulty=d) for d in difficulties]
    tracks = [[s.track(i) for i in range(per_row)] for s in rows]
    fig, axes = plt.subplots(len(rows), per_row, figsize=(2.2 * per_row, 2.7 * len(rows)))
    axes = np.atleast_2d(axes)
    for r, (track_set, row) in enumerate(zip(rows, tracks, strict=True)):
        span = max(np.ptp(t.centerline, axis=0).max() for t in row) + 2 * track_set.width
        for i, track in enumerate(row):
            ax = axes[r, i]
            for wall in (track.left_wall, track.right_wall):
                closed = np.vstack([wall, wall[:1]])
                ax.plot(*closed.T, color="0.2", lw=0.4)
            x, y = track.start_xy
            heading = float(track.heading_at(0.0))
            ax.annotate("", xy=(x + 14 * np.cos(heading), y + 14 * np.sin(heading)),
                        xytext=(x, y), arrowprops={"arrowstyle": "->", "color": "tab:green",
                                                   "lw": 1.2})  # fmt: skip
            ax.plot(x, y, "o", color="tab:green", ms=3)
            centre = 0.5 * (track.centerline.min(axis=0) + track.centerline.max(axis=0))
            ax.set_xlim(centre[0] - span / 2, centre[0] + span / 2)
            ax.set_ylim(centre[1] - span / 2, centre[1] + span / 2)
            ax.set_aspect("equal")
            ax.set_xticks([])
            ax.set_yticks([])
            if i == 0:
                x0, y0 = centre - span / 2 + 0.04 * span
                ax.plot([x0, x0 + 50.0], [y0, y0], color="k", lw=2)
                ax.text(x0, y0 + 0.02 * span, "50 m", fontsize=6)
            stats = track_stats(track)
            ax.set_title(
                f"seed {track_set.seed(i)}: {stats['length']:.0f} m\n"
                f"r {stats['min_radius']:.0f} m, {stats['hairpins_per_km']:.0f} hairpins/km",
                fontsize=7,
            )
        name = difficulties[r] if isinstance(difficulties[r], str) else "difficulty"
        axes[r, 0].set_ylabel(f"{name} ({track_set.difficulty:g})", fontsize=9)
    fig.suptitle(f"procedural tracks of {length:.0f} m, {split} split", fontsize=9)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("docs/figs/procgen_tracks.png"))
    parser.add_argument("--difficulty", nargs="+", default=["easy", "hard"])
    parser.add_argument("--per-row", type=int, default=6)
    parser.add_argument("--length", type=float, default=procedural.DEFAULT_LENGTH)
    parser.add_argument("--split", default="train", choices=["train", "test"])
    parser.add_argument("--dpi", type=int, default=80)
    args = parser.parse_args(argv)
    difficulties = [float(d) if d[:1].isdigit() else d for d in args.difficulty]
    out = plot_procgen_tracks(
        args.out, difficulties, args.per_row, args.length, args.split, args.dpi
    )
    print(f"wrote {out} ({out.stat().st_size / 1024:.0f} KB)")


if __name__ == "__main__":
    main()
