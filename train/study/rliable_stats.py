"""The study's rliable statistics: IQM with stratified-bootstrap intervals per protocol,
performance profiles of the max greedy distance, the probability that the dynamic start beats
the fixed one, and the sample-efficiency curve, with their figures."""

from __future__ import annotations

import traceback
from pathlib import Path

import numpy as np

from mjdrive.analysis import stats
from mjdrive.run_folder import read_columns

__all__ = ["CURVE_POINTS", "best_so_far", "sample_efficiency_scores", "study_statistics"]

#: Points of the sample-efficiency curve.
CURVE_POINTS = 20
#: Thresholds of the performance profile.
PROFILE_POINTS = 51


def best_so_far(run_path: str | Path, grid: np.ndarray) -> np.ndarray:
    """The best greedy distance of a run's evaluations up to each env step of ``grid``
    (the distance best.pt drove; 0 before the first evaluation)."""
    e = read_columns(Path(run_path) / "eval.csv")
    steps, dist = e.get("env_steps", np.zeros(0)), e.get("distance", np.zeros(0))
    ok = np.isfinite(steps) & np.isfinite(dist)
    if not ok.any():
        return np.zeros(len(grid))
    order = np.argsort(steps[ok], kind="stable")
    steps, best = steps[ok][order], np.maximum.accumulate(dist[ok][order])
    idx = np.searchsorted(steps, grid, side="right") - 1
    return np.where(idx >= 0, best[np.maximum(idx, 0)], 0.0)


def sample_efficiency_scores(
    runs: list[dict], n_points: int = CURVE_POINTS
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Env-step grid and ``(runs, 1, points)`` best-so-far distances per protocol.

    The grid ends where the shortest run that did not complete the track ended (a completed
    run keeps the whole track's distance after it stops), so every point has every run.
    """
    ends = [r["env_steps"] or 0 for r in runs if not r["traversals"]]
    end = min(ends) if ends else max((r["env_steps"] or 0 for r in runs), default=0)
    if end <= 0:
        return np.zeros(0), {}
    grid = np.linspace(end / n_points, end, n_points)
    out: dict[str, list] = {}
    for r in runs:
        out.setdefault(r["protocol"], []).append(best_so_far(r["path"], grid))
    return grid, {p: np.asarray(v)[:, None, :] for p, v in out.items()}


def study_statistics(
    runs: list[dict], track_len: float | None, figs: Path, reps: int = stats.DEFAULT_REPS
) -> dict:
    """The rliable section of one track's report; figures drawn into ``figs``.

    Args:
        runs: per-run summaries (:func:`~mjdrive.train.study.summary.summarize_run`).
        track_len: start-to-goal length of the track (the profile's range), if known.
        figs: folder of the figures.
        reps: bootstrap resamples of every interval.

    Returns:
        ``reps``, ``iqm`` (protocol -> n, iqm, ci_low, ci_high of the max greedy distance),
        ``profile`` (protocol -> tau, fraction, ci_low, ci_high), ``improvement`` (P(dynamic
        > fixed) with its interval, or None), ``curve`` (``env_steps`` and protocol -> iqm,
        ci_low, ci_high) and ``figures`` (paths).
    """
    scores: dict[str, list[float]] = {}
    for r in runs:
        if r["max_distance"] is not None:
            scores.setdefault(r["protocol"], []).append(r["max_distance"])
    res: dict = {
        "reps": reps,
        "iqm": {},
        "profile": {},
        "improvement": None,
        "curve": {},
        "figures": [],
    }
    if not scores:
        return res
    res["iqm"] = stats.iqm_intervals(scores, n_boot=reps)
    top = track_len or max(max(v) for v in scores.values())
    taus = np.linspace(0.0, top, PROFILE_POINTS)
    res["profile"] = stats.performance_profile(scores, taus, n_boot=reps)
    if "dynamic" in scores and "fixed" in scores:
        res["improvement"] = stats.probability_of_improvement(
            scores["dynamic"], scores["fixed"], n_boot=reps
        )
    grid, curves = sample_efficiency_scores([r for r in runs if r["max_distance"] is not None])
    if curves:
        res["curve"] = {"env_steps": grid.tolist(), **stats.iqm_curve(curves, n_boot=reps)}
    try:
        res["figures"] = _draw(res, figs)
    except Exception as exc:  # noqa: BLE001 (the numbers must still be written)
        traceback.print_exc()
        res["figures_note"] = f"drawing the statistics figures failed: {exc!r}"
    return res


def _draw(res: dict, figs: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from rliable import plot_utils

    figs.mkdir(parents=True, exist_ok=True)
    paths = []
    prof = res["profile"]
    fig, ax = plt.subplots(figsize=(6, 4))
    plot_utils.plot_performance_profiles(
        {p: np.array(v["fraction"]) for p, v in prof.items()},
        np.array(next(iter(prof.values()))["tau"]),
        performance_profile_cis={p: np.array([v["ci_low"], v["ci_high"]]) for p, v in prof.items()},
        ax=ax,
        xlabel=r"max greedy distance $\tau$ (m)",
        ylabel=r"fraction of runs with distance $> \tau$",
        labelsize="medium",
        ticklabelsize="small",
    )
    ax.legend(loc="upper right")
    fig.tight_layout()
    paths.append(figs / "performance_profile.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    curve = res["curve"]
    if curve:
        protos = [p for p in curve if p != "env_steps"]
        fig, ax = plt.subplots(figsize=(6, 4))
        plot_utils.plot_sample_efficiency_curve(
            np.array(curve["env_steps"]) / 1e6,
            {p: np.array(curve[p]["iqm"]) for p in protos},
            {p: np.array([curve[p]["ci_low"], curve[p]["ci_high"]]) for p in protos},
            algorithms=protos,
            ax=ax,
            xlabel="env steps (millions)",
            ylabel="IQM best greedy distance (m)",
            labelsize="medium",
            ticklabelsize="small",
        )
        ax.legend(loc="lower right")
        fig.tight_layout()
        paths.append(figs / "sample_efficiency.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)
    return [str(p) for p in paths]
