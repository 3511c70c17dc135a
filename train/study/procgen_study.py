"""The procgen study (``mjdrive-reproduce --preset procgen``): how many generated training
tracks a policy needs to drive tracks it has never seen.

One cell per count N of ``track_counts``: its runs train on the first N tracks of the
``"train"`` split (``mjdrive-train --track procgen``, ``task_kwargs num_tracks N``), under
``OUT/procgen-<N>/runs/<protocol>-s<seed>``. Each run's best.pt then drives, from the fixed
start, each of ``test_tracks`` tracks of the ``"test"`` split (never trained on), the first
``min(N, test_tracks)`` of its own training tracks (the other side of the gap) and the
shipped ``paper`` track. Per cell and over seeds: completion rates and lap times, each with
its IQM and stratified-bootstrap interval (rliable), in ``OUT/summary.json`` and
``OUT/RESULTS.md``; the generalisation curve (test completion against N, with the training
tracks' and the gap) in ``OUT/figs/procgen_generalization.png``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mjdrive.train.study.launch import Job
from mjdrive.train.study.presets import StudyConfig, run_name
from mjdrive.train.study.summary import DONE, num, summarize_run

from mjdrive import procedural
from mjdrive.analysis import stats
from mjdrive.provenance import machine_info, now
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = [
    "SHIPPED_TRACK",
    "cell_label",
    "plan_procgen_jobs",
    "evaluate_run",
    "aggregate_procgen",
]

#: The shipped track every policy also drives (the paper's).
SHIPPED_TRACK = "paper"
#: What a cell reports over seeds (one number per run each): key, what it is.
CELL_METRICS = (
    ("test_completion", "completion rate on the unseen test tracks"),
    ("train_completion", "completion rate on its training tracks (up to test_tracks of them)"),
    ("gap", "train_completion - test_completion"),
    ("test_distance_fraction", "mean fraction of each test track driven"),
    ("train_distance_fraction", "mean fraction of each training track driven"),
    ("paper_completion", "the paper track completed (0 or 1)"),
    ("test_lap_min", "median lap over the completed test tracks (sim min)"),
    ("paper_lap_min", "lap on the paper track (sim min; completed runs only)"),
)


def cell_label(num_tracks: int) -> str:
    """The output folder of the cell of ``num_tracks`` training tracks."""
    return f"procgen-{num_tracks}"


def plan_procgen_jobs(study: StudyConfig, out: Path, shared_machine: bool = False) -> list[Job]:
    """One job per (count, protocol, seed), its config file written; DONE runs skipped."""
    from mjdrive.run_folder import write_json

    jobs = []
    for count in study.track_counts:
        runs = out / cell_label(count) / "runs"
        runs.mkdir(parents=True, exist_ok=True)
        for protocol in study.protocols:
            for seed in range(study.first_seed, study.first_seed + study.seeds):
                name = run_name(protocol, seed)
                job = Job(
                    name,
                    cell_label(count),
                    protocol,
                    seed,
                    runs / name,
                    runs / f"{name}.log",
                    runs / f"{name}.json",
                )
                cfg = study.run_config("procgen", protocol, seed, str(runs), count).to_dict()
                if shared_machine and "pin_learner" not in study.train:
                    cfg["pin_learner"] = False
                write_json(job.config_file, cfg)
                job.skipped = (job.run_dir / DONE).is_file()
                jobs.append(job)
    return jobs


def evaluate_run(task: dict) -> dict:
    """Worker: one best.pt on the test tracks, its training tracks and the paper track
    (cached in the run folder as ``procgen_eval.json``, keyed by the settings and best.pt)."""
    import torch

    torch.set_num_threads(1)
    from mjdrive.train.policies.torch_policy import load_policy

    from mjdrive.analysis.generalization import evaluate_cell
    from mjdrive.analysis.track_set_eval import evaluate_track_set, summarize_track_set
    from mjdrive.procedural_set import TrackSet

    best = Path(task["best"])
    cache = best.parent / "procgen_eval.json"
    key = {**{k: v for k, v in task.items() if k != "best"}, "best_mtime": best.stat().st_mtime}
    if cache.is_file():
        try:
            saved = json.loads(cache.read_text(encoding="utf-8"))
            if saved.get("key") == key:
                return saved["result"]
        except (OSError, ValueError):
            pass
    policy = load_policy(best)
    shape = (task["track_length"], task["track_width"], task["difficulty"])
    result: dict[str, Any] = {}
    for split, count in (("test", task["test_tracks"]), ("train", task["train_tracks"])):
        rows = evaluate_track_set(policy, TrackSet(split, count, *shape))
        result[split] = summarize_track_set(rows)
        result[f"{split}_rows"] = [
            {k: r[k] for k in ("track_index", "track_seed", "completed", "mean_distance_fraction")}
            for r in rows
        ]
    paper = evaluate_cell(policy, SHIPPED_TRACK, "fixed_start", 1)
    result["paper"] = {
        "completed": bool(paper["completed"]),
        "distance_fraction": paper["mean_distance_fraction"],
        "lap_min": paper["mean_completion_time_min"] if paper["completed"] else math.nan,
    }
    result = json.loads(json.dumps(result, default=float).replace("NaN", "null"))
    cache.write_text(json.dumps({"key": key, "result": result}) + "\n", encoding="utf-8")
    return result


def _tasks(study: StudyConfig, out: Path) -> tuple[list[dict], list[dict]]:
    """Every finished-enough run (a best.pt) of every cell and its evaluation task."""
    runs, tasks = [], []
    for count in study.track_counts:
        folder = out / cell_label(count) / "runs"
        for d in sorted(p for p in folder.glob("*-s*") if (p / "config.json").is_file()):
            if ".stale-" in d.name:
                continue
            if not (d / "best.pt").is_file():
                print(f"[reproduce] procgen: {d} has no best.pt; skipped", flush=True)
                continue
            cfg = json.loads((d / "config.json").read_text(encoding="utf-8"))
            kw = cfg.get("task_kwargs", {})
            n = int(kw.get("num_tracks", count))
            runs.append({"cell": count, "path": d, "summary": summarize_run(d)})
            tasks.append(
                {
                    "best": str(d / "best.pt"),
                    "test_tracks": study.test_tracks,
                    "train_tracks": min(n, study.test_tracks),
                    "track_length": float(kw.get("track_length", procedural.DEFAULT_LENGTH)),
                    "track_width": float(kw.get("track_width", DEFAULT_WIDTH)),
                    "difficulty": kw.get("difficulty", procedural.DEFAULT_DIFFICULTY),
                }
            )
    return runs, tasks


def _run_numbers(result: dict) -> dict[str, float | None]:
    """The :data:`CELL_METRICS` of one run's evaluation."""
    test, train = result["test"]["completion_rate"], result["train"]["completion_rate"]
    return {
        "test_completion": test,
        "train_completion": train,
        "gap": train - test,
        "test_distance_fraction": num(result["test"]["mean_distance_fraction"]),
        "train_distance_fraction": num(result["train"]["mean_distance_fraction"]),
        "paper_completion": 1.0 if result["paper"]["completed"] else 0.0,
        "test_lap_min": num(result["test"]["median_lap_min"]),
        "paper_lap_min": num(result["paper"]["lap_min"]),
    }


def _over_seeds(values: list, reps: int) -> dict | None:
    """stats.aggregate (IQM with its interval, median, mean) of the finite values."""
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    return stats.aggregate(finite, n_boot=reps) if finite else None


def aggregate_procgen(
    out: Path,
    study: StudyConfig,
    *,
    command: str,
    history: list[dict],
    map_fn: Callable,
    backend: str = "local",
    reps: int = stats.DEFAULT_REPS,
) -> dict:
    """Evaluate every run, then write ``OUT/summary.json``, ``OUT/RESULTS.md`` and the figure.

    Returns:
        The summary (as written to summary.json).
    """
    runs, tasks = _tasks(study, out)
    results = map_fn(evaluate_run, tasks) if tasks else []
    cells: dict[str, dict] = {}
    for count in study.track_counts:
        mine = [(r, res) for r, res in zip(runs, results, strict=True) if r["cell"] == count]
        rows = []
        for r, res in mine:
            s = r["summary"]
            rows.append(
                {
                    "run": s["run"],
                    "seed": s["seed"],
                    "env_steps": s["env_steps"],
                    "episodes": s["episodes"],
                    "wall_time_s": s["wall_time_s"],
                    **_run_numbers(res),
                    "evaluation": res,
                }
            )
        cells[str(count)] = {
            "num_tracks": count,
            "runs": rows,
            **{k: _over_seeds([row[k] for row in rows], reps) for k, _ in CELL_METRICS},
        }
    summary: dict[str, Any] = {
        "generated": now(),
        "command": command,
        "machine": machine_info(),
        "backend": backend,
        "train_commands": history,
        "settings": study.to_dict(),
        "budget_env_steps": study.train.get("max_env_steps"),
        "definitions": dict(CELL_METRICS),
        "reps": reps,
        "cells": cells,
    }
    summary.update(_figure(out, summary))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    (out / "RESULTS.md").write_text(results_md(summary), encoding="utf-8")
    return summary


def _figure(out: Path, summary: dict) -> dict:
    try:
        from mjdrive.analysis.procgen_curve import plot_generalization_curve

        path = plot_generalization_curve(summary, out / "figs" / "procgen_generalization.png")
        return {"figures": [str(path.relative_to(out))]}
    except Exception as exc:  # noqa: BLE001 (the numbers must still be written)
        return {"figures": [], "figures_note": f"drawing the figure failed: {exc!r}"}


def _cell_text(agg: dict | None, pct: bool) -> str:
    """An IQM [interval] entry of the table (``"-"`` without a number)."""
    if agg is None:
        return "-"
    scale, unit = (100.0, " %") if pct else (1.0, "")
    return (
        f"{scale * agg['iqm']:.0f}{unit} [{scale * agg['iqm_ci_low']:.0f}, "
        f"{scale * agg['iqm_ci_high']:.0f}]"
        if pct
        else f"{agg['iqm']:.2f} [{agg['iqm_ci_low']:.2f}, {agg['iqm_ci_high']:.2f}]"
    )


def results_md(summary: dict) -> str:
    """The report: one row per cell, IQM over seeds [95 % interval]."""
    s = summary["settings"]
    lines = [
        "# The procgen study: generalisation across generated tracks",
        "",
        f"`{summary['command']}`, {summary['generated']}, on "
        f"{summary['machine'].get('platform', '?')} "
        f"({summary['machine'].get('cpu_count', '?')} CPUs).",
        "",
        f"DQN, protocol(s) {', '.join(s['protocols'])}, {s['seeds']} seeds per cell, "
        f"{summary['budget_env_steps']} env steps per run; each best.pt from the fixed start of "
        f"{s['test_tracks']} unseen test tracks, up to {s['test_tracks']} of its training "
        f"tracks and the `{SHIPPED_TRACK}` track. IQM over seeds [95 % stratified-bootstrap "
        "interval, rliable].",
        "",
        "| training tracks | runs | test completion | train completion | gap (train - test) "
        "| test / train distance fraction | paper completed | test lap (sim min) "
        "| paper lap (sim min) |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for cell in summary["cells"].values():
        lines.append(
            f"| {cell['num_tracks']} | {len(cell['runs'])} | "
            + " | ".join(
                _cell_text(cell[k], pct=not k.endswith("_min"))
                if k != "distance_fraction"
                else f"{_cell_text(cell['test_distance_fraction'], True)} / "
                f"{_cell_text(cell['train_distance_fraction'], True)}"
                for k in (
                    "test_completion",
                    "train_completion",
                    "gap",
                    "distance_fraction",
                    "paper_completion",
                    "test_lap_min",
                    "paper_lap_min",
                )
            )
            + " |"
        )
    lines += ["", *(f"![generalisation curve]({f})" for f in summary.get("figures", []))]
    if summary.get("figures_note"):
        lines.append(summary["figures_note"])
    return "\n".join(lines) + "\n"
