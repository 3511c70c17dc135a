"""The generalisation step of a study: every run's ``best.pt`` in the cells of
:mod:`mjdrive.analysis.generalization`, cached per run, run on the study's backend."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mjdrive.train.study.presets import StudyConfig
from mjdrive.train.study.summary import num

__all__ = [
    "GEN_SEED",
    "GEN_COLUMNS",
    "held_out_tracks",
    "generalize_one",
    "run_generalization",
    "generalization_matrix",
    "generalization_settings",
]

#: Seed of every generalisation evaluation (the same cells for every run).
GEN_SEED = 0
GEN_COLUMNS = (
    "run",
    "protocol",
    "seed",
    "cell",
    "track",
    "episodes",
    "completion_rate",
    "mean_distance",
    "mean_distance_fraction",
    "mean_completion_time_min",
)

#: ``map(fn, items) -> list`` of a backend: runs ``fn`` on every item, in order.
MapFn = Callable[[Callable[[dict], Any], list[dict]], list]


def held_out_tracks(train_track: str) -> list[str]:
    """Every shipped track but the training track and the oval."""
    from mjdrive.assets import track_names

    label = Path(str(train_track)).stem
    return [t for t in track_names() if t not in (label, "oval")]


def generalization_settings(study: StudyConfig, track: str) -> dict:
    """The settings of one track's generalisation cells, as the report records them."""
    return {
        "n_starts": study.generalization_starts,
        "n_randomized": study.generalization_randomized,
        "n_jittered": study.generalization_jittered,
        "seed": GEN_SEED,
        "max_episode_seconds": float(study.generalization_seconds) or None,
        "held_out": held_out_tracks(track),
    }


def generalize_one(task: dict) -> list[dict]:
    """Worker: the generalisation rows of one best.pt (cached in the run folder)."""
    import torch

    torch.set_num_threads(1)
    from mjdrive.train.policies.torch_policy import load_policy

    from mjdrive.analysis.generalization import evaluate_generalization

    best = Path(task["best"])
    cache = best.parent / "generalization.json"
    key = {
        k: task[k]
        for k in (
            "train_track",
            "held_out",
            "n_starts",
            "n_randomized",
            "n_jittered",
            "max_episode_seconds",
            "seed",
        )
    }
    key["best_mtime"] = best.stat().st_mtime
    if cache.is_file():
        try:
            saved = json.loads(cache.read_text(encoding="utf-8"))
            if saved.get("key") == key:
                return saved["rows"]
        except (OSError, ValueError):
            pass
    rows = evaluate_generalization(
        load_policy(best),
        train_track=task["train_track"],
        held_out=task["held_out"],
        n_starts=task["n_starts"],
        n_randomized=task["n_randomized"],
        n_jittered=task.get("n_jittered", 0),
        max_episode_seconds=task["max_episode_seconds"],
        seed=task["seed"],
    )
    rows = [{k: (num(v) if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    cache.write_text(json.dumps({"key": key, "rows": rows}) + "\n", encoding="utf-8")
    return rows


def run_generalization(
    study: StudyConfig, track: str, runs: list[dict], out: Path, map_fn: MapFn
) -> list[dict]:
    """Evaluate every run with a best.pt; write ``out/generalization.csv``.

    Args:
        study: the study (its generalisation caps).
        track: the runs' training track (a run's own config.json wins).
        runs: per-run summaries (:func:`~mjdrive.train.study.summary.summarize_run`).
        out: the track's output folder.
        map_fn: the backend's ``map``.

    Returns:
        One row per run and cell (:data:`GEN_COLUMNS`).
    """
    settings = generalization_settings(study, track)
    tasks, owners = [], []
    for r in runs:
        if not r["has_best"]:
            print(f"[reproduce] generalisation: {r['run']} has no best.pt; skipped", flush=True)
            continue
        run_track = r["track"] or track
        tasks.append(
            {
                "best": str(Path(r["path"]) / "best.pt"),
                "train_track": run_track,
                **settings,
                "held_out": held_out_tracks(run_track),
            }
        )
        owners.append(r)
    results = map_fn(generalize_one, tasks) if tasks else []
    rows_out = []
    for r, rows in zip(owners, results, strict=True):
        for row in rows or []:
            rows_out.append(
                {
                    "run": r["run"],
                    "protocol": r["protocol"],
                    "seed": r["seed"],
                    **{k: row.get(k) for k in GEN_COLUMNS if k in row},
                }
            )
    with open(out / "generalization.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(GEN_COLUMNS), extrasaction="ignore")
        w.writeheader()
        for row in rows_out:
            w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in GEN_COLUMNS})
    return rows_out


def generalization_matrix(rows: list[dict]) -> dict:
    """protocol -> cell -> median (over seeds) completion rate and distance fraction."""
    mat: dict[str, dict[str, dict]] = {}
    for r in rows:
        mat.setdefault(r["protocol"], {}).setdefault(r["cell"], {"c": [], "f": []})
        cell = mat[r["protocol"]][r["cell"]]
        cell["c"].append(r["completion_rate"])
        cell["f"].append(r["mean_distance_fraction"])
    res: dict[str, dict[str, dict]] = {}
    for proto, cells in mat.items():
        res[proto] = {}
        for cell, v in cells.items():
            c = [x for x in v["c"] if x is not None]
            f = [x for x in v["f"] if x is not None]
            res[proto][cell] = {
                "n": len(v["c"]),
                "completion_rate": float(np.median(c)) if c else None,
                "distance_fraction": float(np.median(f)) if f else None,
            }
    return res
