"""Generalisation table (mjdrive.analysis.generalization) and robust statistics."""

import math

import numpy as np
import pytest

from mjdrive.analysis.generalization import (
    DEFAULT_RANDOMIZATION,
    ROW_KEYS,
    evaluate_generalization,
    format_table,
    range_heuristic_policy,
)
from mjdrive.analysis.stats import aggregate, iqm

# ---------------------------------------------------------------------- evaluate_generalization


@pytest.fixture(scope="module")
def table():
    return evaluate_generalization(
        range_heuristic_policy, train_track="oval", held_out=("technical",), n_starts=2,
        n_randomized=2, seed=0, max_episode_seconds=20.0,
    )


def test_table_has_one_row_per_cell(table):
    assert [r["cell"] for r in table] == [
        "train_fixed", "train_unseen_starts", "held_out:technical", "train_randomized",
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
        lambda obs: 0, train_track="oval", held_out=(), n_starts=0, n_randomized=0,
        max_episode_seconds=2.0,
    )
    assert len(rows) == 1 and rows[0]["mean_distance"] <= 2.0 * 20.0


def test_cells_can_be_skipped_and_randomisation_overridden():
    rows = evaluate_generalization(
        range_heuristic_policy, train_track="oval", held_out=(), n_starts=0,
        randomization={"range_noise": 0.1}, n_randomized=1, max_episode_seconds=3.0,
    )
    assert [r["cell"] for r in rows] == ["train_fixed", "train_randomized"]
    assert set(DEFAULT_RANDOMIZATION) == {
        "range_noise", "friction_range", "motor_gain_range", "lateral_jitter", "yaw_jitter",
    }


def test_policy_reset_is_called_per_episode():
    class Policy:
        resets = 0

        def reset(self):
            Policy.resets += 1

        def __call__(self, obs):
            assert obs.shape == (10,)
            return 1

    evaluate_generalization(Policy(), "oval", held_out=(), n_starts=2, n_randomized=0,
                            max_episode_seconds=1.0)
    assert Policy.resets == 3


@pytest.mark.parametrize("kwargs", [{"n_starts": -1}, {"max_episode_seconds": 0.0},
                                    {"n_randomized": 1.5}])
def test_bad_arguments_raise(kwargs):
    with pytest.raises(ValueError):
        evaluate_generalization(lambda obs: 0, "oval", held_out=(), **kwargs)


# ---------------------------------------------------------------------- aggregate


def test_aggregate_on_one_to_eight():
    out = aggregate(np.arange(1, 9))
    assert out["n"] == 8
    assert out["median"] == 4.5
    # numpy linear quantiles: position 0.25 * 7 = 1.75 -> 2.75; 0.75 * 7 = 5.25 -> 6.25.
    assert out["q25"] == pytest.approx(2.75) and out["q75"] == pytest.approx(6.25)
    assert out["iqr"] == pytest.approx(3.5)
    assert out["iqm"] == pytest.approx(4.5)  # mean of 3, 4, 5, 6
    assert out["mean"] == pytest.approx(4.5)
    assert 1.0 <= out["iqm_ci_low"] <= out["iqm"] <= out["iqm_ci_high"] <= 8.0


def test_iqm_drops_the_outer_quarters():
    # Sorted: -50, 0, | 1, 2, 3, 4, | 100, 1000: drop 2 each side -> mean(1, 2, 3, 4) = 2.5.
    assert iqm([1000, 1, 2, 3, 4, 100, -50, 0]) == pytest.approx(2.5)
    # 10 values: floor(10 / 4) = 2 dropped each side -> mean of the middle six.
    assert iqm(range(10)) == pytest.approx(np.mean([2, 3, 4, 5, 6, 7]))
    # Fewer than four values: nothing dropped.
    assert iqm([1.0, 2.0, 6.0]) == pytest.approx(3.0)
    # IQM is robust where the mean is not.
    assert aggregate([1, 2, 3, 4, 5, 6, 7, 1e6])["iqm"] == pytest.approx(4.5)


def test_aggregate_constant_and_single_values_have_a_zero_width_ci():
    out = aggregate([3.0, 3.0, 3.0, 3.0])
    assert out["iqm"] == out["iqm_ci_low"] == out["iqm_ci_high"] == 3.0
    assert out["iqr"] == 0.0
    one = aggregate([7.0])
    assert one["median"] == one["iqm"] == one["iqm_ci_low"] == one["iqm_ci_high"] == 7.0


def test_aggregate_bootstrap_is_seeded_and_narrows_with_n():
    rng = np.random.default_rng(1)
    small, large = rng.normal(0, 1, 8), rng.normal(0, 1, 400)
    assert aggregate(small, seed=3) == aggregate(small, seed=3)
    w_small = aggregate(small)["iqm_ci_high"] - aggregate(small)["iqm_ci_low"]
    w_large = aggregate(large)["iqm_ci_high"] - aggregate(large)["iqm_ci_low"]
    assert w_large < w_small
    big = aggregate(large, n_boot=500)
    assert big["iqm_ci_low"] < 0.0 < big["iqm_ci_high"]  # true IQM of N(0, 1) is 0


@pytest.mark.parametrize("bad", [[], [1.0, float("nan")], [1.0, float("inf")]])
def test_aggregate_rejects_empty_or_non_finite(bad):
    with pytest.raises(ValueError):
        aggregate(bad)


def test_aggregate_rejects_bad_options():
    with pytest.raises(ValueError):
        aggregate([1, 2], n_boot=0)
    with pytest.raises(ValueError):
        aggregate([1, 2], confidence=1.0)
