"""mjdrive.analysis.stats: rliable's aggregates on tiny hand-made runs, against hand values."""

import numpy as np
import pytest
from conftest import require_module

from mjdrive.analysis.stats import (
    aggregate,
    iqm,
    iqm_curve,
    iqm_intervals,
    performance_profile,
    probability_of_improvement,
)

require_module("rliable", "stats")  # in the dev extra: skips here, fails under CI=true
REPS = 200  # few resamples: these tests check values, not coverage


def test_aggregate_on_one_to_eight():
    out = aggregate(np.arange(1, 9), n_boot=REPS)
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
    assert aggregate([1, 2, 3, 4, 5, 6, 7, 1e6], n_boot=REPS)["iqm"] == pytest.approx(4.5)


def test_iqm_pools_runs_and_tasks():
    # 4 runs x 2 tasks: 8 scores, the middle four of the sorted 0, 1, ..., 7 are 2..5.
    scores = np.arange(8.0).reshape(4, 2)
    (est,) = iqm_intervals({"a": scores}, n_boot=REPS).values()
    assert est["n"] == 4 and est["iqm"] == pytest.approx(3.5)
    assert est["ci_low"] <= 3.5 <= est["ci_high"]


def test_constant_and_single_values_have_a_zero_width_interval():
    out = aggregate([3.0, 3.0, 3.0, 3.0], n_boot=REPS)
    assert out["iqm"] == out["iqm_ci_low"] == out["iqm_ci_high"] == 3.0
    assert out["iqr"] == 0.0
    one = aggregate([7.0], n_boot=REPS)
    assert one["median"] == one["iqm"] == one["iqm_ci_low"] == one["iqm_ci_high"] == 7.0


def test_the_bootstrap_is_seeded_and_narrows_with_n():
    rng = np.random.default_rng(1)
    small, large = rng.normal(0, 1, 8), rng.normal(0, 1, 200)
    assert aggregate(small, seed=3, n_boot=REPS) == aggregate(small, seed=3, n_boot=REPS)
    a, b = aggregate(small, n_boot=REPS), aggregate(large, n_boot=REPS)
    assert b["iqm_ci_high"] - b["iqm_ci_low"] < a["iqm_ci_high"] - a["iqm_ci_low"]
    assert b["iqm_ci_low"] < 0.0 < b["iqm_ci_high"]  # the true IQM of N(0, 1) is 0


def test_probability_of_improvement_counts_pairs():
    # x = 3, 5, 7 against y = 1, 4, 6: x wins 1 + 2 + 3 = 6 of the 9 pairs.
    p = probability_of_improvement([3, 5, 7], [1, 4, 6], n_boot=REPS)
    assert p["p"] == pytest.approx(6 / 9) and (p["n_x"], p["n_y"]) == (3, 3)
    assert 0.0 <= p["ci_low"] <= p["p"] <= p["ci_high"] <= 1.0
    # a tie counts one half: 174 > 100 (1) and 100 = 100 (0.5) of 2 pairs
    assert probability_of_improvement([174, 100], [100], n_boot=REPS)["p"] == pytest.approx(0.75)
    # two tasks: the mean of the per-task probabilities (1 and 0)
    two = probability_of_improvement([[2, 0], [3, 0]], [[1, 5]], n_boot=REPS)
    assert two["p"] == pytest.approx(0.5)


def test_performance_profile_is_the_fraction_above_each_threshold():
    prof = performance_profile({"a": [10, 20, 30, 40]}, [0, 15, 25, 40], n_boot=REPS)["a"]
    assert prof["tau"] == [0, 15, 25, 40]
    assert prof["fraction"] == pytest.approx([1.0, 0.75, 0.5, 0.0])  # strictly above tau
    assert all(
        lo <= f <= hi
        for lo, f, hi in zip(prof["ci_low"], prof["fraction"], prof["ci_high"], strict=True)
    )


def test_iqm_curve_is_the_iqm_at_every_point():
    # 4 runs, 1 task, 3 points; run i scores i * (1, 10, 100): IQM drops runs 0 and 3.
    curves = np.array([[[i * 1.0, i * 10.0, i * 100.0]] for i in range(4)])
    out = iqm_curve({"a": curves}, n_boot=REPS)["a"]
    assert out["iqm"] == pytest.approx([1.5, 15.0, 150.0])
    assert all(
        lo <= v <= hi for lo, v, hi in zip(out["ci_low"], out["iqm"], out["ci_high"], strict=True)
    )


@pytest.mark.parametrize("bad", [[], [1.0, float("nan")], [1.0, float("inf")]])
def test_empty_or_non_finite_scores_are_refused(bad):
    with pytest.raises(ValueError, match="empty|NaN"):
        aggregate(bad)


def test_bad_options_are_named():
    with pytest.raises(ValueError, match="n_boot"):
        aggregate([1, 2], n_boot=0)
    with pytest.raises(ValueError, match="confidence"):
        aggregate([1, 2], confidence=1.0)
    with pytest.raises(ValueError, match="same tasks"):
        probability_of_improvement([[1, 2]], [[1]])
