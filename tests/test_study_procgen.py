"""The procgen study: its preset, its cells' run configs, its report and a whole tiny study."""

from __future__ import annotations

import json
import re

import pytest
from mjdrive.train.study import cli
from mjdrive.train.study.presets import preset
from mjdrive.train.study.procgen_study import CELL_METRICS, _run_numbers, results_md

from mjdrive.analysis import stats


def test_the_preset_is_the_documented_study():
    study = preset("procgen")
    assert study.tracks == ("procgen",) and study.protocols == ("dynamic",)
    assert (study.seeds, study.track_counts, study.test_tracks) == (3, (1, 10, 100), 20)
    assert study.train["max_env_steps"] == 1_000_000 and study.train["max_episodes"] == 0


def test_each_cell_trains_on_its_count_of_tracks():
    study = preset("procgen", train={"task_kwargs": {"difficulty": "hard"}})
    for n, evals in ((1, 1), (10, 3), (100, 3)):
        cfg = study.run_config("procgen", "dynamic", 0, "runs", n)
        assert cfg.track == "procgen" and cfg.start == "dynamic"
        assert cfg.task_kwargs == {"num_tracks": n, "cache_size": n, "difficulty": "hard"}
        assert cfg.eval_episodes == evals


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"track_counts": ()}, "'track_counts'=\\[\\] must be one or more"),
        ({"track_counts": (0, 10)}, "numbers of training tracks >= 1"),
        ({"test_tracks": 0}, "'test_tracks'=0 must be >= 1"),
        ({"tracks": ("procgen", "oval")}, "trains on generated tracks only"),
        ({"train": {"task_kwargs": {"difficulty": "insane"}}}, "difficulty must be"),
    ],
)
def test_bad_study_values_are_named(overrides, match):
    with pytest.raises(ValueError, match=match):
        preset("procgen", **overrides)


def test_track_counts_need_the_procgen_track():
    with pytest.raises(ValueError, match="'track_counts' needs tracks \\['procgen'\\]"):
        preset("quick", track_counts=(1, 10))


def _result(test, train, paper_lap=None):
    return {
        "test": {"completion_rate": test, "mean_distance_fraction": 0.5, "median_lap_min": 6.0},
        "train": {"completion_rate": train, "mean_distance_fraction": 0.9, "median_lap_min": 5.0},
        "paper": {"completed": paper_lap is not None, "lap_min": paper_lap},
    }


def test_a_runs_numbers_and_the_gap():
    got = _run_numbers(_result(0.25, 0.75, paper_lap=30.0))
    assert set(got) == {k for k, _ in CELL_METRICS}
    assert got["gap"] == 0.5 and got["paper_completion"] == 1.0 and got["paper_lap_min"] == 30.0
    none = _run_numbers(_result(0.0, 0.0))
    assert none["paper_completion"] == 0.0 and none["paper_lap_min"] is None


def _summary(aggregate) -> dict:
    """A procgen summary of two cells of 3 seeds, each metric over seeds by ``aggregate``."""
    cells = {}
    for n, tests in ((1, [0.0, 0.05, 0.1]), (10, [0.3, 0.4, 0.5])):
        rows = [_run_numbers(_result(t, 0.9)) for t in tests]
        cells[str(n)] = {
            "num_tracks": n,
            "runs": rows,
            **{
                k: aggregate([r[k] for r in rows]) if rows[0][k] is not None else None
                for k, _ in CELL_METRICS
            },
        }
    return {
        "command": "mjdrive-reproduce --preset procgen",
        "generated": "now",
        "machine": {"platform": "test", "cpu_count": 2},
        "settings": {"protocols": ["dynamic"], "seeds": 3, "test_tracks": 20},
        "budget_env_steps": 500_000,
        "cells": cells,
        "figures": ["figs/procgen_generalization.png"],
    }


def _mean_and_range(values) -> dict:
    """An aggregate of the shape of stats.aggregate's: the mean, the range as interval."""
    return {"iqm": sum(values) / len(values), "iqm_ci_low": min(values), "iqm_ci_high": max(values)}


def test_the_report_table():
    text = results_md(_summary(_mean_and_range))
    # IQM [interval] of test and train completion and of the gap, per cell
    assert (
        "| 1 | 3 | 5 % [0, 10] | 90 % [90, 90] | 85 % [80, 90] | 50 % [50, 50] / 90 % [90" in text
    )
    assert "| 10 | 3 | 40 % [30, 50] | 90 % [90, 90] | 50 % [40, 60] |" in text
    assert "6.00 [6.00, 6.00] | - |" in text  # test lap; no paper lap


@pytest.mark.slow
def test_the_figure_from_rliable_intervals(tmp_path):
    pytest.importorskip("matplotlib")
    from mjdrive.analysis.procgen_curve import plot_generalization_curve

    summary = _summary(lambda values: stats.aggregate(values, n_boot=50))
    text = results_md(summary)
    # IQM [interval] of test and train completion and of the gap, per cell
    assert re.search(r"\| 1 \| 3 \| 5 % \[\d+, \d+\] \| 90 % \[90, 90\] \| 85 % \[", text)
    assert re.search(r"\| 10 \| 3 \| 40 % \[\d+, \d+\] \| 90 % \[90, 90\] \| 50 % \[", text)
    path = plot_generalization_curve(summary, tmp_path / "curve.png")
    assert path.stat().st_size > 10_000


@pytest.mark.slow
def test_a_tiny_procgen_study_end_to_end(tmp_path):
    pytest.importorskip("rliable")
    out = tmp_path / "study"
    argv = [
        "--preset", "procgen", "--out", str(out), "--track-counts", "1", "3", "--seeds", "1",
        "--test-tracks", "2", "--max-env-steps", "200", "--num-envs", "1",
        "--learning-starts", "50", "--eval-every", "2", "--bootstrap-reps", "50",
        "--task-kwargs", json.dumps({"track_length": 300.0, "time_limit": 10.0}),
    ]  # fmt: skip
    assert cli.main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["budget_env_steps"] == 200
    assert [c["num_tracks"] for c in summary["cells"].values()] == [1, 3]
    for cell in summary["cells"].values():
        (run,) = cell["runs"]
        assert 0 < run["env_steps"] <= 200  # the last finished episode's count, in budget
        ev = run["evaluation"]
        assert ev["test"]["tracks"] == 2
        assert ev["train"]["tracks"] == min(cell["num_tracks"], 2)
        assert [r["track_seed"] for r in ev["test_rows"]] == [1_000_000_000, 1_000_000_001]
        assert cell["test_completion"]["n"] == 1
    cfg = json.loads((out / "procgen-3" / "runs" / "dynamic-s0" / "config.json").read_text())
    assert cfg["task_kwargs"]["num_tracks"] == 3 and cfg["track"] == "procgen"
    assert (out / "figs" / "procgen_generalization.png").is_file()
    assert "| 3 | 1 |" in (out / "RESULTS.md").read_text()
