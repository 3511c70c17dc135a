"""Aggregates over a handful of runs, with rliable (Agarwal et al. 2021, "Deep RL at the edge
of the statistical precipice").

Few-seed RL results are summarised by the interquartile mean (IQM, the 25 % trimmed mean) with
a stratified-bootstrap confidence interval, performance profiles (the fraction of runs scoring
above each threshold), the probability that one protocol beats another, and IQM curves over
training. Scores are arrays of shape ``(runs, tasks)`` (``(runs, tasks, points)`` for curves);
a study on one track has one task. rliable comes with the ``stats`` extra:
``pip install "mjdrive[stats]"``.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = [
    "DEFAULT_REPS",
    "iqm",
    "aggregate",
    "iqm_intervals",
    "performance_profile",
    "probability_of_improvement",
    "iqm_curve",
]

#: Bootstrap resamples of every interval.
DEFAULT_REPS = 2000


def _rliable():
    try:
        from rliable import library, metrics
    except ImportError:
        raise ImportError(
            'the study statistics need rliable: pip install "mjdrive[stats]"'
        ) from None
    return library, metrics


def _intervals(scores: Mapping, func: Callable, reps: int, seed: int, confidence: float):
    """rliable's stratified-bootstrap point and interval estimates (quietly)."""
    library, _ = _rliable()
    if int(reps) != reps or reps < 1:
        raise ValueError(f"n_boot must be a positive integer, got {reps!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    # rliable's stratified bootstrap draws its indices from numpy's global generator (its
    # random_state reaches only arch): seed that, and put its state back afterwards
    state = np.random.get_state()
    np.random.seed(seed)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FutureWarning)  # arch: random_state deprecated
            return library.get_interval_estimates(
                scores,
                func,
                reps=int(reps),
                confidence_interval_size=confidence,
                random_state=np.random.RandomState(seed),
            )
    finally:
        np.random.set_state(state)


def _scores(values, ndim: int = 2, name: str = "values") -> np.ndarray:
    """Finite float scores as an array of ``ndim`` dimensions (1-D input: one task)."""
    try:
        x = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be numbers") from None
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != ndim:
        raise ValueError(
            f"{name} must have shape (runs, tasks{', points' * (ndim == 3)}), got {x.shape}"
        )
    if x.size == 0:
        raise ValueError(f"{name} is empty: nothing to aggregate")
    if not np.all(np.isfinite(x)):
        raise ValueError(f"{name} contain NaN or infinite entries")
    return x


def iqm(values) -> float:
    """Interquartile mean (rliable's ``aggregate_iqm``: ``scipy.stats.trim_mean(x, 0.25)``;
    with fewer than four values nothing is dropped and it is the plain mean)."""
    _, metrics = _rliable()
    return float(metrics.aggregate_iqm(_scores(values)))


def aggregate(values, n_boot: int = DEFAULT_REPS, seed: int = 0, confidence: float = 0.95) -> dict:
    """Median, IQR, and the IQM with its bootstrap confidence interval, of one number per run.

    Args:
        values: 1-D sequence of finite numbers (e.g. one final score per seed).
        n_boot: Bootstrap resamples.
        seed: Seed of the bootstrap.
        confidence: Coverage of the percentile interval (default 95 %).

    Returns:
        ``n``, ``mean``, ``median``, ``q25``, ``q75``, ``iqr`` (``q75 - q25``; quantiles by
        numpy's default linear interpolation), ``iqm``, ``iqm_ci_low``, ``iqm_ci_high``.

    Raises:
        ValueError: empty or non-finite values, ``n_boot < 1`` or a confidence outside (0, 1).
    """
    x = _scores(values)
    if x.shape[1] != 1:
        raise ValueError(f"values must be one number per run, got shape {x.shape}")
    est = iqm_intervals({"x": x}, n_boot=n_boot, seed=seed, confidence=confidence)["x"]
    q25, median, q75 = np.percentile(x, [25.0, 50.0, 75.0])
    return {
        "n": len(x),
        "mean": float(np.mean(x)),
        "median": float(median),
        "q25": float(q25),
        "q75": float(q75),
        "iqr": float(q75 - q25),
        "iqm": est["iqm"],
        "iqm_ci_low": est["ci_low"],
        "iqm_ci_high": est["ci_high"],
    }


def iqm_intervals(
    scores: Mapping[str, Any], n_boot: int = DEFAULT_REPS, seed: int = 0, confidence: float = 0.95
) -> dict[str, dict]:
    """The IQM of each group's ``(runs, tasks)`` scores with a stratified-bootstrap interval.

    Returns:
        ``{group: {"n", "iqm", "ci_low", "ci_high"}}``.
    """
    _, metrics = _rliable()
    data = {k: _scores(v, name=f"scores[{k!r}]") for k, v in scores.items()}
    point, ci = _intervals(
        data, lambda s: np.array([metrics.aggregate_iqm(s)]), n_boot, seed, confidence
    )
    return {
        k: {
            "n": len(data[k]),
            "iqm": float(point[k][0]),
            "ci_low": float(ci[k][0, 0]),
            "ci_high": float(ci[k][1, 0]),
        }
        for k in data
    }


def performance_profile(
    scores: Mapping[str, Any],
    taus: Sequence[float],
    n_boot: int = DEFAULT_REPS,
    seed: int = 0,
    confidence: float = 0.95,
) -> dict[str, dict]:
    """Score distributions: the fraction of runs (over all tasks) scoring above each tau.

    Returns:
        ``{group: {"tau", "fraction", "ci_low", "ci_high"}}`` (lists, one entry per tau).
    """
    library, _ = _rliable()
    data = {k: _scores(v, name=f"scores[{k!r}]") for k, v in scores.items()}
    tau = np.asarray(taus, dtype=float)
    point, ci = _intervals(
        data, lambda s: library.score_distributions(s, tau), n_boot, seed, confidence
    )
    return {
        k: {
            "tau": tau.tolist(),
            "fraction": point[k].tolist(),
            "ci_low": ci[k][0].tolist(),
            "ci_high": ci[k][1].tolist(),
        }
        for k in data
    }


def probability_of_improvement(
    x: Sequence, y: Sequence, n_boot: int = DEFAULT_REPS, seed: int = 0, confidence: float = 0.95
) -> dict:
    """P(X > Y): the chance that a run of X scores above a run of Y (ties count one half),
    averaged over tasks, with a bootstrap interval resampling X's and Y's runs apart.

    Returns:
        ``{"p", "ci_low", "ci_high", "n_x", "n_y"}``.
    """
    _, metrics = _rliable()
    sx, sy = _scores(x, name="x"), _scores(y, name="y")
    if sx.shape[1] != sy.shape[1]:
        raise ValueError(f"x and y must score the same tasks: {sx.shape[1]} vs {sy.shape[1]}")
    point, ci = _intervals(
        {"xy": (sx, sy)},
        lambda a, b: np.array([metrics.probability_of_improvement(a, b)]),
        n_boot,
        seed,
        confidence,
    )
    return {
        "p": float(point["xy"][0]),
        "ci_low": float(ci["xy"][0, 0]),
        "ci_high": float(ci["xy"][1, 0]),
        "n_x": len(sx),
        "n_y": len(sy),
    }


def iqm_curve(
    curves: Mapping[str, Any], n_boot: int = DEFAULT_REPS, seed: int = 0, confidence: float = 0.95
) -> dict[str, dict]:
    """IQM at every point of ``(runs, tasks, points)`` curves, with bootstrap bands.

    Returns:
        ``{group: {"iqm", "ci_low", "ci_high"}}`` (lists, one entry per point).
    """
    _, metrics = _rliable()
    data = {k: _scores(v, ndim=3, name=f"curves[{k!r}]") for k, v in curves.items()}

    def per_point(s: np.ndarray) -> np.ndarray:
        return np.array([metrics.aggregate_iqm(s[..., i]) for i in range(s.shape[-1])])

    point, ci = _intervals(data, per_point, n_boot, seed, confidence)
    return {
        k: {"iqm": point[k].tolist(), "ci_low": ci[k][0].tolist(), "ci_high": ci[k][1].tolist()}
        for k in data
    }
