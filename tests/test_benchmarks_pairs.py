"""benchmarks/pairs.py: interleaved measurements and the median of paired ratios, on fake
measurements whose values are known (no timing)."""

from __future__ import annotations

import math
import os

import pytest

from benchmarks import pairs


class DriftingMachine:
    """A machine whose speed changes from one call to the next: ``speed[k]`` for the k-th
    measurement of any variant. A variant of true rate r measures ``r * speed[k]``."""

    def __init__(self, speed):
        self.speed = list(speed)
        self.k = 0

    def variant(self, rate: float):
        def measure() -> float:
            value = rate * self.speed[self.k]
            self.k += 1
            return value

        return measure


def test_interleave_runs_round_robin_in_order_with_warmup():
    calls = []
    samples = pairs.interleave(
        {"a": lambda: calls.append("a") or 1.0, "b": lambda: calls.append("b") or 2.0},
        repeats=3,
        warmup=1,
    )
    assert calls == ["a", "b"] * 4  # one warm-up round, then A B A B A B
    assert samples == {"a": [1.0] * 3, "b": [2.0] * 3}
    with pytest.raises(ValueError):
        pairs.interleave({"a": lambda: 1.0}, repeats=0)
    calls.clear()
    pairs.interleave(
        {"a": lambda: calls.append("a"), "b": lambda: calls.append("b")}, 3, alternate=True
    )
    assert calls == ["a", "b", "b", "a", "a", "b"]


def test_paired_median_recovers_the_ratio_where_best_of_n_does_not():
    # B is truly 2x A. The machine is slow most of the time; one fast moment (1.6x) falls on
    # a measurement of A only, and the speed drifts slowly between rounds.
    speed = [1.0, 1.0, 1.6, 0.98, 0.9, 0.9, 0.95, 0.95, 0.85, 0.85]
    m = DriftingMachine(speed)
    s = pairs.interleave({"a": m.variant(100.0), "b": m.variant(200.0)}, repeats=5)
    best = pairs.best_of_ratio(s["b"], s["a"])
    assert best == pytest.approx(200 / 160)  # the fast moment of A sets it: 1.25, not 2
    r = pairs.ratio(s["b"], s["a"])
    assert r["median"] == pytest.approx(2.0)  # four of five pairs saw one speed
    assert r["min"] == pytest.approx(2 * 0.98 / 1.6) and r["max"] == pytest.approx(2.0)
    assert r["n"] == 5 and len(r["values"]) == 5 and r["q1"] <= r["median"] <= r["q3"]


def test_paired_median_under_a_smooth_drift_is_near_the_truth():
    # A sinusoidal drift of +-30 % over the run: neighbouring calls see nearly one speed.
    speed = [1 + 0.3 * math.sin(k / 3) for k in range(40)]
    m = DriftingMachine(speed)
    s = pairs.interleave({"a": m.variant(50.0), "b": m.variant(150.0)}, repeats=20)
    assert pairs.ratio(s["b"], s["a"])["median"] == pytest.approx(3.0, rel=0.12)


def test_summary_and_format():
    s = pairs.summary([3.0, 1.0, 2.0, 5.0, 4.0])
    assert (s["median"], s["min"], s["max"], s["q1"], s["q3"]) == (3.0, 1.0, 5.0, 2.0, 4.0)
    one = pairs.summary([1.5])
    assert one["median"] == one["q1"] == one["q3"] == 1.5 and one["n"] == 1
    assert pairs.format_ratio(s, 2) == "3.00 [min 1.00, max 5.00; IQR 2.00-4.00; n 5]"
    with pytest.raises(ValueError):
        pairs.paired([1.0, 2.0], [1.0])
    with pytest.raises(ValueError):
        pairs.summary([])


def test_machine_facts():
    facts = pairs.machine_facts()
    assert facts["cores"] == os.cpu_count() and facts["cpu"]
    assert len(facts["load_average"]) == 3
    assert facts["mujoco"] and facts["numpy"] and facts["python"]
    line = pairs.format_machine(facts)
    assert "load average" in line and facts["cpu"] in line
