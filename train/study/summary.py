"""The numbers of one run folder (their aggregates per protocol: :mod:`.protocol_aggregates`).

Definitions (docs/REPRODUCE.md): the *stall episode* of a run is the first evaluation episode
at which the best-so-far greedy distance reached 95 % of the run's final maximum; the *first
traversal* is the first ``eval.csv`` row with ``completed`` true.
"""

from __future__ import annotations

import csv
import functools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from mjdrive.train.config import BEFORE_FIELD, TrainConfig

from mjdrive.run_folder import read_columns

__all__ = [
    "DONE",
    "FRACTIONS",
    "AGG_METRICS",
    "stall_episode",
    "run_settings",
    "differing_settings",
    "shared_settings",
    "summarize_run",
]

#: Written into a run folder once its trainer exited 0.
DONE = "DONE"
#: Stall episode: best-so-far greedy distance >= this fraction of the run's maximum.
STALL_FRACTION = 0.95
#: Fractions of a run (of its training episodes) at which the greedy distance is reported;
#: 0.725 is the paper's episode 29 000 of 40 000.
FRACTIONS = (0.1, 0.25, 0.5, 0.725, 1.0)
#: Training episodes (the last ones of a run) that the failure map is drawn from.
FAILURE_EPISODES = 2000
#: config.json fields a report does not compare across runs (set per run, or cosmetic).
NOT_COMPARED = (
    "name",
    "runs_dir",
    "seed",
    "start",
    "track",
    "device",
    "progress",
    "tensorboard",
    "torch_threads",
)

AGG_METRICS = (
    ("max_distance", "max greedy distance (m)"),
    ("stall_episode", "stall episode (95 % of max)"),
    ("early_mean_distance", "mean training distance, eps = 1 phase (m)"),
    ("first_traversal_episode", "first traversal: episode"),
    ("first_traversal_env_steps", "first traversal: env steps"),
    ("first_traversal_wall_time_s", "first traversal: wall time (s)"),
    ("lap_time_first_min", "lap time at first traversal (min)"),
    ("lap_time_best_min", "best lap time (min)"),
    ("lap_time_final_min", "lap time of the final policy, best.pt (min)"),
    ("lap_time_reduction_pct", "lap time reduction (%)"),
    ("episodes", "episodes"),
    ("env_steps", "env steps"),
    ("wall_time_s", "wall time (s)"),
)


def num(x) -> float | None:
    """JSON-friendly float: None for missing / NaN."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _int(x) -> int | None:
    v = num(x)
    return None if v is None else int(round(v))


def stall_episode(
    episodes: np.ndarray, distances: np.ndarray, fraction: float = STALL_FRACTION
) -> int | None:
    """First eval episode at which the best-so-far greedy distance reached ``fraction`` of
    the final maximum (None without evaluations)."""
    ok = np.isfinite(distances) & np.isfinite(episodes)
    ep, d = episodes[ok], distances[ok]
    if d.size == 0:
        return None
    order = np.argsort(ep, kind="stable")
    ep, d = ep[order], d[order]
    best = np.maximum.accumulate(d)
    return int(ep[int(np.argmax(best >= fraction * best[-1]))])


@functools.cache
def _trainer_defaults() -> dict:
    return TrainConfig().to_dict()


def run_settings(cfg: dict) -> dict:
    """The compared trainer settings of one config.json; a field it lacks takes the value
    the trainer used before that option existed (``config.BEFORE_FIELD``), else today's
    default."""
    defaults = _trainer_defaults()
    return {
        k: cfg[k] if k in cfg else BEFORE_FIELD.get(k, defaults[k])
        for k in defaults
        if k not in NOT_COMPARED
    }


def _shared(runs: list[dict], key: str) -> bool:
    return len({json.dumps(r.get("train_settings", {}).get(key)) for r in runs}) <= 1


def differing_settings(runs: list[dict]) -> list[str]:
    """The trainer settings whose value is not the same in every run (config.json)."""
    keys = list(dict.fromkeys(k for r in runs for k in r.get("train_settings", {})))
    return [k for k in keys if not _shared(runs, k)]


def shared_settings(runs: list[dict]) -> dict:
    """The trainer settings every run shares, with their value, and ``fixed_start_fraction``:
    the share of the dynamic runs' start draws at the fixed start (``task_kwargs``; 0 is the
    paper's method), when every dynamic run has the same."""
    if not runs:
        return {}
    shared = {k: v for k, v in runs[0].get("train_settings", {}).items() if _shared(runs, k)}
    fractions = {
        float((r.get("train_settings", {}).get("task_kwargs") or {}).get("fixed_start_fraction", 0))
        for r in runs
        if r.get("protocol") == "dynamic"
    }
    if len(fractions) == 1:
        shared["fixed_start_fraction"] = fractions.pop()
    return shared


#: The evaluation numbers of a run, None until its eval.csv gives them (in summary.json's
#: order).
EVAL_NUMBERS = (
    "max_distance",
    "max_distance_episode",
    "max_distance_env_steps",
    "stall_episode",
    "stall_fraction_of_run",
    "first_traversal_episode",
    "first_traversal_env_steps",
    "first_traversal_wall_time_s",
    "lap_time_first_min",
    "lap_time_best_min",
    "lap_time_best_episode",
    "lap_time_reduction_pct",
    "lap_time_final_min",
    "final_policy_episode",
    "eval_completion_after_first_traversal",
)


def summarize_run(run_dir: Path) -> dict:
    """Every per-run number of the study, from config.json, metrics.csv and eval.csv."""
    run_dir = Path(run_dir)
    cfg = {}
    if (run_dir / "config.json").is_file():
        cfg = json.loads((run_dir / "config.json").read_text(encoding="utf-8"))
    m = read_columns(run_dir / "metrics.csv")
    e = read_columns(run_dir / "eval.csv")
    start = str(cfg.get("start") or "unknown").removesuffix("_start")
    out: dict[str, Any] = {
        "run": run_dir.name,
        "path": str(run_dir),
        "protocol": start,
        "seed": cfg.get("seed"),
        "track": cfg.get("track"),
        "done": (run_dir / DONE).is_file(),
        "has_best": (run_dir / "best.pt").is_file(),
        "train_settings": run_settings(cfg),
    }
    out.update(_training_numbers(m, cfg))
    out["failures"] = failure_summary(run_dir, cfg)
    ep = e.get("episode", np.zeros(0))
    out["evals"] = int(len(ep))
    # the eval file can hold a later episode than metrics after a kill; take the larger
    if len(ep):
        out["episodes"] = max(out["episodes"], _int(np.nanmax(ep)))
        out["env_steps"] = max(out["env_steps"] or 0, _int(np.nanmax(e["env_steps"])))
        wall_e = num(np.nanmax(e["wall_time"]))
        out["wall_time_s"] = max(out["wall_time_s"] or 0.0, wall_e or 0.0)
    out.update(dict.fromkeys(EVAL_NUMBERS))
    out["traversals"] = 0
    out["distance_at_fraction"] = {f"{f:g}": None for f in FRACTIONS}
    if not len(ep):
        return out
    _eval_numbers(out, e)
    final = _final_policy_eval(run_dir, cfg, e)
    if final is not None:
        out["final_policy_episode"] = _int(final.get("episode"))
        if final.get("completed"):
            out["lap_time_final_min"] = num(final.get("completion_time_min"))
    return out


def _training_numbers(m: dict, cfg: dict) -> dict[str, Any]:
    """The numbers of metrics.csv (the training episodes): counts, wall time, distances."""
    out: dict[str, Any] = {}
    m_ep = m.get("episode", np.zeros(0))
    n_ep = len(m_ep)
    out["episodes"] = _int(np.nanmax(m_ep)) if n_ep else 0
    out["env_steps"] = _int(m["env_steps"][-1]) if n_ep else 0
    out["wall_time_s"] = num(m["wall_time"][-1]) if n_ep else 0.0
    # eps = 1 phase: the paper's "first 1000 episodes"
    n_early = min(int(cfg.get("exploration_episodes") or 1000), n_ep)
    out["early_episodes"] = n_early
    out["early_mean_distance"] = num(np.nanmean(m["distance"][:n_early])) if n_early else None
    out["train_max_distance"] = num(np.nanmax(m["distance"])) if n_ep else None
    return out


def _eval_numbers(out: dict[str, Any], e: dict) -> None:
    """Fill ``out``'s evaluation numbers from a non-empty eval.csv (rows in episode order):
    the maximum distance and the stall, the distance at each fraction of the run, the first
    traversal and the lap times."""
    ep, d = e["episode"], e["distance"]
    order = np.argsort(ep, kind="stable")
    ep, d = ep[order], d[order]
    steps, wall = e["env_steps"][order], e["wall_time"][order]
    completed = np.nan_to_num(e["completed"][order]) > 0.5
    lap = e["completion_time_min"][order]
    if np.isfinite(d).any():
        i = int(np.nanargmax(d))  # argmax: the first row with the maximum
        out["max_distance"] = num(d[i])
        out["max_distance_episode"] = _int(ep[i])
        out["max_distance_env_steps"] = _int(steps[i])
        out["stall_episode"] = stall_episode(ep, d)
        if out["episodes"]:
            out["stall_fraction_of_run"] = out["stall_episode"] / out["episodes"]
    total = out["episodes"] or int(ep[-1])
    for f in FRACTIONS:
        at = ep <= f * total + 1e-9
        out["distance_at_fraction"][f"{f:g}"] = num(d[at][-1]) if at.any() else None
    out["traversals"] = int(completed.sum())
    if completed.any():
        _traversal_numbers(out, ep, steps, wall, completed, lap)


def _traversal_numbers(
    out: dict[str, Any],
    ep: np.ndarray,
    steps: np.ndarray,
    wall: np.ndarray,
    completed: np.ndarray,
    lap: np.ndarray,
) -> None:
    """Fill ``out``'s first-traversal and lap-time numbers (eval rows in episode order, at
    least one of them completed)."""
    i = int(np.argmax(completed))
    out["first_traversal_episode"] = _int(ep[i])
    out["first_traversal_env_steps"] = _int(steps[i])
    out["first_traversal_wall_time_s"] = num(wall[i])
    out["lap_time_first_min"] = num(lap[i])
    if i + 1 < len(completed):  # does training hold it? the evaluations after the first
        out["eval_completion_after_first_traversal"] = float(completed[i + 1 :].mean())
    laps = np.where(completed & np.isfinite(lap), lap, np.inf)
    j = int(np.argmin(laps))
    if np.isfinite(laps[j]):
        out["lap_time_best_min"] = num(laps[j])
        out["lap_time_best_episode"] = _int(ep[j])
        first = out["lap_time_first_min"]
        if first:
            out["lap_time_reduction_pct"] = 100.0 * (first - laps[j]) / first


def _final_policy_eval(run_dir: Path, cfg: dict, e: dict) -> dict | None:
    """The evaluation that made ``best.pt`` (the final policy): the record best.pt holds, or,
    without one, the eval.csv row the run's ``--best-by`` rule picks (the first best).

    Under ``--best-by starts`` that is not the fastest lap, so the final policy's lap is
    read here and not taken from the fastest evaluation.
    """
    best = run_dir / "best.pt"
    if best.is_file():
        from mjdrive.train.runs.checkpoint import CheckpointError, load_checkpoint

        try:
            record = load_checkpoint(best).get("eval")
        except CheckpointError:
            record = None
        if isinstance(record, dict):
            return record
    n = len(e.get("episode", ()))
    if not n:
        return None
    from mjdrive.train.policies.training_eval import eval_key

    rule = TrainConfig(
        best_by=cfg.get("best_by", "fixed"), eval_starts=int(cfg.get("eval_starts") or 0)
    )
    rows = [
        {
            "episode": e["episode"][i],
            "completed": bool(np.nan_to_num(e["completed"][i]) > 0.5),
            "completion_time_min": e["completion_time_min"][i],
            "distance": e["distance"][i],
            **{k: e[k][i] for k in ("starts_distance", "starts_completed") if k in e},
        }
        for i in range(n)
    ]
    return max(rows, key=lambda r: eval_key(r, rule))  # max keeps the first of equals


def failure_summary(run_dir: Path, cfg: dict) -> dict | None:
    """Where the run's last training episodes ended (`mjdrive.analysis.crash_map`), or None.

    None when the run has no metrics rows or its track cannot be loaded here.
    """
    from mjdrive.analysis import crash_bins
    from mjdrive.centerline import TrackError, load_track

    path = run_dir / "metrics.csv"
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))[-FAILURE_EPISODES:]
    if not rows or "start_arc_length" not in rows[0]:
        return None
    try:
        track = load_track(cfg.get("track") or "paper")
        cm = crash_bins.crash_map(rows, track)
    except (TrackError, ValueError, OSError):
        return None
    h = np.nan_to_num(cm.hazard, nan=-1.0)
    worst = int(np.argmax(h))
    return {
        "episodes": cm.episodes,
        "from_episode": _int(num(rows[0].get("episode"))),
        "traversal_probability": cm.traversal_probability(track.goal_s or track.length),
        "features": cm.by_feature(),
        "worst_bin_m": [float(cm.edges[worst]), float(cm.edges[worst + 1])],
        "worst_bin_label": cm.labels[worst],
        "worst_bin_hazard": float(cm.hazard[worst]),
    }
