"""The numbers of a protocol across its seeds: every per-run metric's aggregate (IQM, median,
bootstrap intervals) and the study's headline medians.

The per-run numbers they aggregate are :func:`~mjdrive.train.study.summary.summarize_run`'s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from mjdrive.train.study.summary import AGG_METRICS, FRACTIONS

__all__ = ["aggregate_protocol", "headline"]


def aggregate_protocol(runs: list[dict], reps: int = 2000) -> dict:
    """``mjdrive.analysis.stats.aggregate`` (``reps`` bootstrap resamples) of every per-run
    metric over the seeds that have it."""
    from mjdrive.analysis.stats import aggregate

    res: dict[str, Any] = {
        "n_runs": len(runs),
        "traversed": sum(r["first_traversal_episode"] is not None for r in runs),
    }
    for key, _ in AGG_METRICS:
        vals = [r[key] for r in runs if r.get(key) is not None]
        res[key] = aggregate(vals, n_boot=reps) if vals else {"n": 0}
    for f in FRACTIONS:
        vals = [
            r["distance_at_fraction"][f"{f:g}"]
            for r in runs
            if r["distance_at_fraction"][f"{f:g}"] is not None
        ]
        res[f"distance_at_{f:g}"] = aggregate(vals, n_boot=reps) if vals else {"n": 0}
    return res


def _median(values) -> float | None:
    vals = [v for v in values if v is not None and np.isfinite(v)]
    return float(np.median(vals)) if vals else None


def _censored_median(values) -> float | None:
    """Median over every seed, a seed without the event counting as later than all the others;
    ``None`` when that puts the median among them (half the seeds or more never got there)."""
    vals = [math.inf if v is None else float(v) for v in values]
    if not vals:
        return None
    med = float(np.median(vals))
    return med if math.isfinite(med) else None


def _ratio(run: dict) -> float | None:
    """A run's final lap over its first one (the paper's 6.2 / 11.0 = 0.56)."""
    first, final = run.get("lap_time_first_min"), run.get("lap_time_final_min")
    return final / first if first and final is not None else None


def headline(runs: list[dict], gen_rows: list[dict] | None = None) -> dict:
    """The study's headline numbers per protocol, rates as fractions (docs/RESULTS.md's table).

    The time to the first traversal is the median over all the seeds, one that never
    traversed counting as later than any (:func:`_censored_median`); the other numbers are
    medians over the seeds that have them (lap times: the seeds that traversed).

    ``lap_final_min`` is the lap of each run's final policy, ``best.pt`` (the rule, fixed in
    advance, is the run's ``--best-by``: with ``fixed`` the fixed-start evaluation that
    completed with the shortest lap, with ``starts`` the one that completed most starts);
    the generalisation rates are that policy's, in the ``train_jittered_fixed`` and
    ``train_unseen_starts`` cells. ``fine_tune_episode_share_median`` is the episodes trained
    after the first traversal over the episodes to it (the paper's: 36 000 / 54 000 = 0.67).
    """
    rows = gen_rows or []

    def cell(run: dict, name: str) -> float | None:
        for r in rows:
            if r["run"] == run["run"] and r["cell"] == name:
                return r.get("completion_rate")
        return None

    out: dict[str, dict] = {}
    for proto in ("dynamic", "fixed"):
        rs = [r for r in runs if r["protocol"] == proto]
        traversed = [r for r in rs if r["first_traversal_episode"] is not None]
        h: dict[str, Any] = {"seeds": len(rs), "traversed": len(traversed)}
        if proto == "dynamic":
            h.update(
                first_traversal_wall_s_median=_censored_median(
                    r["first_traversal_wall_time_s"] for r in rs
                ),
                first_traversal_env_steps_median=_censored_median(
                    r["first_traversal_env_steps"] for r in rs
                ),
                first_traversal_episode_median=_censored_median(
                    r["first_traversal_episode"] for r in rs
                ),
                eval_completion_after_first_traversal=_median(
                    r["eval_completion_after_first_traversal"] for r in traversed
                ),
                completion_rate_jittered_fixed=_median(cell(r, "train_jittered_fixed") for r in rs),
                completion_rate_unseen_starts=_median(cell(r, "train_unseen_starts") for r in rs),
                lap_first_min_median=_median(r["lap_time_first_min"] for r in traversed),
                lap_final_min_median=_median(r["lap_time_final_min"] for r in traversed),
                lap_final_over_first_median=_median(_ratio(r) for r in traversed),
                fine_tune_episode_share_median=_median(
                    (r["episodes"] - r["first_traversal_episode"]) / r["first_traversal_episode"]
                    for r in traversed
                    if r["first_traversal_episode"]
                ),
            )
        else:
            h.update(
                max_distance_m_median=_median(r["max_distance"] for r in rs),
                stall_episode_median=_median(r["stall_episode"] for r in rs),
                stall_fraction_of_run_median=_median(r["stall_fraction_of_run"] for r in rs),
            )
        out[proto] = h
    return out
