"""Robust summary statistics for a handful of runs (numpy only).

Few-seed RL results are summarised by the median, the interquartile range and the
interquartile mean (IQM, the mean of the middle 50 %), with a percentile-bootstrap 95 %
confidence interval of the IQM, as recommended by Agarwal et al. (2021, "Deep RL at the edge
of the statistical precipice"). ``aggregate`` is the one entry point.
"""

from __future__ import annotations

import numpy as np


def iqm(values) -> float:
    """Interquartile mean: the mean after dropping ``floor(n / 4)`` values at each end.

    This is ``scipy.stats.trim_mean(values, 0.25)`` (the convention of ``rliable``); with
    fewer than four values nothing is dropped and it is the plain mean.
    """
    x = _as_finite_1d(values)
    return float(_iqm_sorted(np.sort(x)[None, :])[0])


def aggregate(values, n_boot: int = 2000, seed: int = 0, confidence: float = 0.95) -> dict:
    """Median, IQR, IQM and a bootstrap confidence interval of the IQM.

    Args:
        values: 1-D sequence of finite numbers (e.g. one final score per seed).
        n_boot: Bootstrap resamples (with replacement, same size as ``values``).
        seed: Seed of the bootstrap's ``numpy.random.Generator``.
        confidence: Coverage of the percentile interval (default 95 %).

    Returns:
        ``n``, ``mean``, ``median``, ``q25``, ``q75``, ``iqr`` (``q75 - q25``; quantiles by
        numpy's default linear interpolation), ``iqm``, ``iqm_ci_low``, ``iqm_ci_high``.

    Raises:
        ValueError: empty or non-finite values, ``n_boot < 1`` or a confidence outside (0, 1).
    """
    x = _as_finite_1d(values)
    if int(n_boot) != n_boot or n_boot < 1:
        raise ValueError(f"n_boot must be a positive integer, got {n_boot!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    n = len(x)
    q25, median, q75 = np.percentile(x, [25.0, 50.0, 75.0])
    rng = np.random.default_rng(seed)
    samples = np.sort(x[rng.integers(0, n, size=(int(n_boot), n))], axis=1)
    boot = _iqm_sorted(samples)
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(boot, [alpha, 1.0 - alpha])
    return {
        "n": n,
        "mean": float(np.mean(x)),
        "median": float(median),
        "q25": float(q25),
        "q75": float(q75),
        "iqr": float(q75 - q25),
        "iqm": float(_iqm_sorted(np.sort(x)[None, :])[0]),
        "iqm_ci_low": float(lo),
        "iqm_ci_high": float(hi),
    }


def _iqm_sorted(rows: np.ndarray) -> np.ndarray:
    """IQM of every row of an array whose rows are sorted."""
    n = rows.shape[1]
    k = n // 4
    return rows[:, k : n - k].mean(axis=1)


def _as_finite_1d(values) -> np.ndarray:
    try:
        x = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError("values must be a sequence of numbers") from None
    if x.size == 0:
        raise ValueError("values is empty: nothing to aggregate")
    if not np.all(np.isfinite(x)):
        raise ValueError("values contain NaN or infinite entries")
    return x
