"""Generalisation table (mjdrive.analysis.generalization)."""

import math

import numpy as np
import pytest

from mjdrive.analysis.generalization import (
    DEFAULT_JITTER,
    DEFAULT_RANDOMIZATION,
    ROW_KEYS,
    evaluate_generalization,
    format_table,
    range_heuristic_policy,
)

# ---------------------------------------------------------------------- evaluate_generalization


@pytest.fixture(scope="module")
def table():
    return evaluate_generalization(
        range_heuristic_policy,
        train_track="oval",
        held_out=("technical",),
        n_starts=2,
        n_randomized=2,
        seed=0,
        max_episode_seconds=20.0,
    )


def test_table_has_one_row_per_cell(table):
    assert [r["cell"] for r in table] == [
        "train_fixed",
        "train_unseen_starts",
        "held_out:technical",
        "train_randomized",
    ]
    assert [r["track"] for r in table] == ["oval", "oval", "technical", "oval"]
    assert [r["episodes"] for r in table] == [1, 2, 1, 2]
    for row in table:
        assert tuple(row) == ROW_KEYS


def test_rates_and_distances_are_in_range(table):
    for row in table:
        assert 0.0 <= row["completion_rate"] <= 1.0
        assert row["completed"] == round(row["completion_rate"] * row["episodes"])
        assert row["mean_distance"] >= 0.0
        assert 0.0 <= row["mean_distance_fraction"]
        assert 0.0 <= row["mean_progress_fraction"] <= 1.0
        assert len(row["distances"]) == row["episodes"]
        assert all(d >= 0 for d in row["distances"])
        assert row["mean_distance"] == pytest.approx(np.mean(row["distances"]))
        t = row["mean_completion_time_min"]
        assert math.isnan(t) if row["completed"] == 0 else t > 0
    assert "| train_fixed | oval |" in format_table(table)


def test_time_cap_bounds_the_episodes():
    """20 s at most 20 m/s: no episode can get further than 400 m."""
    rows = evaluate_generalization(
        lambda obs: 0,
        train_track="oval",
        held_out=(),
        n_starts=0,
        n_randomized=0,
        max_episode_seconds=2.0,
    )
    assert len(rows) == 1 and rows[0]["mean_distance"] <= 2.0 * 20.0


def test_cells_can_be_skipped_and_randomisation_overridden():
    rows = evaluate_generalization(
        range_heuristic_policy,
        train_track="oval",
        held_out=(),
        n_starts=0,
        randomization={"range_noise": 0.1},
        n_randomized=1,
        max_episode_seconds=3.0,
    )
    assert [r["cell"] for r in rows] == ["train_fixed", "train_randomized"]
    assert set(DEFAULT_RANDOMIZATION) == {
        "range_noise",
        "friction_range",
        "motor_gain_range",
        "lateral_jitter",
        "yaw_jitter",
    }


def test_jittered_fixed_starts_are_fixed_starts_with_the_dynamic_jitter():
    """The cell's drives start at arc 0, each with another offset: a policy that ignores its
    observation drives them differently."""
    rows = evaluate_generalization(
        lambda obs: 0,  # straight ahead, whatever it sees
        train_track="oval",
        held_out=(),
        n_starts=0,
        n_randomized=0,
        n_jittered=4,
        max_episode_seconds=8.0,
    )
    assert [r["cell"] for r in rows] == ["train_fixed", "train_jittered_fixed"]
    jit = rows[1]
    assert jit["episodes"] == 4 and len(set(np.round(jit["distances"], 6))) == 4
    assert DEFAULT_JITTER == {"lateral_jitter": 0.5, "yaw_jitter": 0.15}


def test_policy_reset_is_called_per_episode():
    class Policy:
        resets = 0

        def reset(self):
            Policy.resets += 1

        def __call__(self, obs):
            assert obs.shape == (10,)
            return 1

    evaluate_generalization(
        Policy(), "oval", held_out=(), n_starts=2, n_randomized=0, max_episode_seconds=1.0
    )
    assert Policy.resets == 3


@pytest.mark.parametrize(
    "kwargs",
    [{"n_starts": -1}, {"max_episode_seconds": 0.0}, {"n_randomized": 1.5}, {"n_jittered": -2}],
)
def test_bad_arguments_raise(kwargs):
    with pytest.raises(ValueError):
        evaluate_generalization(lambda obs: 0, "oval", held_out=(), **kwargs)
