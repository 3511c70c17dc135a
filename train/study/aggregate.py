"""Aggregate a study's run folders into ``summary.json``, ``RESULTS.md`` and ``figs/`` per
track (and, over several tracks, an index report with the cross-track IQM)."""

from __future__ import annotations

import json
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from mjdrive.train.study.generalization_step import (
    generalization_matrix,
    generalization_settings,
    run_generalization,
)
from mjdrive.train.study.launch import Job
from mjdrive.train.study.presets import PROTOCOLS, StudyConfig
from mjdrive.train.study.protocol_aggregates import aggregate_protocol, headline
from mjdrive.train.study.report import write_index_md, write_results_md
from mjdrive.train.study.rliable_stats import study_statistics
from mjdrive.train.study.summary import (
    STALL_FRACTION,
    differing_settings,
    shared_settings,
    summarize_run,
)

from mjdrive.analysis import stats
from mjdrive.provenance import machine_info, now

__all__ = ["DEFINITIONS", "find_track_dirs", "find_run_dirs", "aggregate_track", "write_index"]

DEFINITIONS = {
    "stall_episode": f"first eval episode at which the best-so-far greedy distance reached "
    f"{STALL_FRACTION:.0%} of the run's final maximum",
    "first_traversal": "first eval.csv row with completed true",
    "lap_time_reduction_pct": "100 * (first lap - best lap) / first lap, over completed evals",
    "early_mean_distance": "mean training-episode distance over the first "
    "exploration_episodes episodes (eps = 1)",
    "distance_at_fraction": "greedy distance of the last eval at or before that fraction of "
    "the run's episodes",
    "sample_efficiency": "IQM over seeds of the best greedy distance so far, against env steps",
}


def find_track_dirs(out: Path) -> list[Path]:
    """The track folders of a study's output: ``out`` when it holds ``runs/``, else every
    subfolder that does."""
    if (out / "runs").is_dir():
        return [out]
    return sorted(p for p in out.iterdir() if (p / "runs").is_dir()) if out.is_dir() else []


def find_run_dirs(track_dir: Path) -> list[Path]:
    """The run folders (with config.json) of one track folder, fixed before dynamic."""
    runs = track_dir / "runs"
    if not runs.is_dir():
        return []
    return sorted(
        (
            p
            for p in runs.iterdir()
            if p.is_dir() and (p / "config.json").is_file() and ".stale-" not in p.name
        ),
        key=_run_sort_key,
    )


def _run_sort_key(p: Path):
    proto, _, seed = p.name.rpartition("-s")
    order = PROTOCOLS.index(proto) if proto in PROTOCOLS else len(PROTOCOLS)
    return (order, proto, int(seed) if seed.isdigit() else 0, p.name)


def _track_length(track: str) -> float | None:
    try:
        from mjdrive.centerline import load_track

        return float(load_track(track).goal_s)
    except Exception:  # noqa: BLE001 (a report without the length is still a report)
        return None


def aggregate_track(
    track_dir: Path,
    study: StudyConfig,
    *,
    command: str,
    history: list[dict],
    map_fn: Callable,
    jobs: list[Job] | None = None,
    backend: str = "local",
    from_runs: bool = False,
    reps: int = stats.DEFAULT_REPS,
) -> dict:
    """Summarise one track's runs; write its summary.json, RESULTS.md and figs/.

    Args:
        track_dir: the track's output folder (holds ``runs/``).
        study: the study (its generalisation caps; its settings when not ``from_runs``).
        command: the command line of this report.
        history: the training invocations recorded in ``reproduce.json``.
        map_fn: the backend's ``map`` (generalisation).
        jobs: the jobs this invocation trained (None: re-aggregation only).
        backend: the backend's name, for the report.
        from_runs: describe the protocols and seeds of the runs found, not the study's.
        reps: bootstrap resamples of every interval.

    Returns:
        The summary (as written to summary.json).
    """
    run_dirs = find_run_dirs(track_dir)
    runs = [summarize_run(d) for d in run_dirs]
    protos = list(
        dict.fromkeys(
            [p for p in PROTOCOLS if any(r["protocol"] == p for r in runs)]
            + [r["protocol"] for r in runs]
        )
    )
    track = next((r["track"] for r in runs if r["track"]), None) or study.tracks[0]
    track_len = _track_length(track)
    summary: dict[str, Any] = {
        "generated": now(),
        "command": command,
        "track_dir": str(track_dir),
        "machine": machine_info(),
        "train_commands": history,
        "track_length_m": track_len,
        "definitions": DEFINITIONS,
        "settings": _settings(study, track, backend, runs, protos, from_runs),
        "shared_settings": shared_settings(runs),
        "differing_settings": differing_settings(runs),
        "runs": runs,
        "aggregate": {
            p: aggregate_protocol([r for r in runs if r["protocol"] == p], reps) for p in protos
        },
        "compute": _compute(runs),
    }
    if jobs is not None:
        summary["jobs"] = [j.record() for j in jobs if j.run_dir.parent.parent == track_dir]
    figs = track_dir / "figs"
    summary["statistics"] = study_statistics(runs, track_len, figs, reps=reps)
    summary.update(_figures(track_dir, run_dirs, figs))
    rows: list[dict] = []
    if not study.generalization:
        summary["generalization_note"] = "skipped (--no-generalization)"
    elif runs:
        rows = run_generalization(study, track, runs, track_dir, map_fn)
        summary["generalization"] = generalization_matrix(rows)
        summary["generalization_settings"] = generalization_settings(study, track)
    summary.update(headline(runs, rows))  # top-level "dynamic" and "fixed"
    (track_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    write_results_md(summary, track_dir / "RESULTS.md")
    return summary


def _settings(
    study: StudyConfig,
    track: str,
    backend: str,
    runs: list[dict],
    protos: list[str],
    from_runs: bool,
) -> dict[str, Any]:
    """The study settings a track's summary records: the study's, for this track and
    backend; with ``from_runs``, the protocols and seeds of the runs found."""
    settings: dict[str, Any] = {**study.to_dict(), "tracks": [track], "backend": backend}
    if from_runs and runs:  # the report covers the runs found, not one command's plan
        seeds = sorted({int(r["seed"]) for r in runs if r["seed"] is not None})
        settings.update(protocols=protos, first_seed=seeds[0] if seeds else 0, seeds=len(seeds))
    return settings


def _compute(runs: list[dict]) -> dict[str, Any]:
    """The compute the runs took: their count, env steps, episodes and wall time."""
    return {
        "runs": len(runs),
        "env_steps": int(sum(r["env_steps"] or 0 for r in runs)),
        "episodes": int(sum(r["episodes"] or 0 for r in runs)),
        "wall_time_s": float(sum(r["wall_time_s"] or 0.0 for r in runs)),
    }


def _figures(track_dir: Path, run_dirs: list[Path], figs: Path) -> dict[str, Any]:
    """Draw the runs' figures into ``figs`` (mjdrive-plot); ``{"figures": [...]}``, and a
    ``figures_note`` when plotting failed (the numbers are written all the same)."""
    out: dict[str, Any] = {}
    if run_dirs:
        try:
            from mjdrive.analysis import plots

            plots.main([str(d) for d in run_dirs] + ["-o", str(figs)])
        except Exception as exc:  # noqa: BLE001 (the numbers must still be written)
            traceback.print_exc()
            out["figures_note"] = f"plotting failed: {exc!r}"
    out["figures"] = sorted(str(p.relative_to(track_dir)) for p in figs.glob("*.png"))
    return out


def write_index(
    out: Path, summaries: dict[str, dict], command: str, reps: int = stats.DEFAULT_REPS
) -> dict:
    """The report over several tracks: ``out/RESULTS.md`` and ``out/summary.json``.

    The score of a run is its max greedy distance over the track's start-to-goal length;
    rliable's stratified bootstrap resamples the runs within each track.
    """
    fractions: dict[str, list[list[float]]] = {}
    for s in summaries.values():
        length = s.get("track_length_m") or 0.0
        for p in s["aggregate"]:
            col = [
                (r["max_distance"] or 0.0) / length if length else 0.0
                for r in s["runs"]
                if r["protocol"] == p
            ]
            fractions.setdefault(p, []).append(col)
    scores = {
        p: np.array(cols).T
        for p, cols in fractions.items()
        if len(cols) == len(summaries) and len({len(c) for c in cols}) == 1
    }
    index: dict[str, Any] = {
        "generated": now(),
        "command": command,
        "reps": reps,
        "tracks": {t: Path(s["track_dir"]).name for t, s in summaries.items()},
        "iqm": stats.iqm_intervals(scores, n_boot=reps) if scores else {},
        "improvement": (
            stats.probability_of_improvement(scores["dynamic"], scores["fixed"], n_boot=reps)
            if {"dynamic", "fixed"} <= set(scores)
            else None
        ),
    }
    (out / "summary.json").write_text(json.dumps(index, indent=2) + "\n", encoding="utf-8")
    write_index_md(index, out / "RESULTS.md")
    return index
