"""What the figures of ``mjdrive-plot`` share: the run reader (:class:`Run`,
:func:`load_run`), the moving average, and the matplotlib plumbing (the Agg backend, the boxed
note of an empty or partial figure, saving).

The figure families: :mod:`mjdrive.analysis.training_curves` (Fig. 2, 4/5, 6) and
:mod:`mjdrive.analysis.track_maps` (Fig. 3 and a track alone); :mod:`mjdrive.analysis.plots`
writes them all. Nothing here imports torch or MuJoCo.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.run_folder import CONFIG, EVAL, METRICS, is_run_dir, read_columns

__all__ = ["Run", "load_run", "moving_average", "pyplot", "note", "save_figure"]


def pyplot():
    """matplotlib.pyplot on the Agg backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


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


def note(ax, text: str) -> None:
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


def save_figure(fig, path: Path) -> Path:
    """Write ``fig`` to ``path`` (folders created, 150 dpi), close it, return ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=150)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
