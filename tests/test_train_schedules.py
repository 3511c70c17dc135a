"""Eq. 9 epsilon schedule: exact values, monotonicity, floor, fine-tune phase."""

import numpy as np
import pytest
from mjdrive.train.agent.schedules import EpsilonSchedule, epsilon_eq9, linear_lr


def test_eq9_key_points():
    kw = dict(exploration=1000, k_max=40_000, power=2.0, eps_start=0.95, eps_min=0.05)
    assert epsilon_eq9(1, **kw) == 1.0
    assert epsilon_eq9(1000, **kw) == 1.0
    # k = 1001: 0.95 * (1 - 1/39000)^2
    assert epsilon_eq9(1001, **kw) == pytest.approx(0.95 * (1 - 1 / 39_000) ** 2, rel=1e-12)
    assert epsilon_eq9(1001, **kw) == pytest.approx(0.94995, abs=1e-4)
    # k_max: base 0 -> floored at eps_min; past k_max it stays there
    assert epsilon_eq9(40_000, **kw) == 0.05
    assert epsilon_eq9(90_000, **kw) == 0.05
    # a hand-computed middle point: k = 20 500 -> 0.95 * (1 - 0.5)^2 = 0.2375
    assert epsilon_eq9(20_500, **kw) == pytest.approx(0.2375)


@pytest.mark.parametrize("power", [0.5, 1.0, 2.0, 3.0])
def test_eq9_monotone_non_increasing(power):
    ks = np.arange(1, 45_001)
    eps = np.array([epsilon_eq9(int(k), k_max=40_000, power=power) for k in ks])
    assert np.all(np.diff(eps) <= 0)
    assert eps.max() == 1.0 and eps.min() == pytest.approx(0.05)


def test_eq9_no_floor_reaches_zero():
    assert epsilon_eq9(40_000, k_max=40_000, eps_min=0.0) == 0.0


def test_fine_tune_phase():
    s = EpsilonSchedule(exploration=10, k_max=100, power=2.0, eps_min=0.05, fine_tune_eps=0.01)
    assert s(5) == 1.0
    assert s(50) > 0.05
    s.fine_tune_from = 51
    assert s(50) > 0.05  # episodes before the switch keep eq. 9
    assert s(51) == 0.01 and s(10_000) == 0.01
    off = EpsilonSchedule(exploration=10, k_max=100, fine_tune_eps=None)
    off.fine_tune_from = 1
    assert off(50) == epsilon_eq9(50, exploration=10, k_max=100)


def test_linear_lr_constant_then_line_then_constant():
    kw = dict(lr=3e-4, lr_final=3e-5, start=1000, steps=2000)
    assert linear_lr(0, **kw) == 3e-4
    assert linear_lr(1000, **kw) == 3e-4
    assert linear_lr(2000, **kw) == pytest.approx(1.65e-4)
    assert linear_lr(3000, **kw) == pytest.approx(3e-5)
    assert linear_lr(10**9, **kw) == pytest.approx(3e-5)
    assert linear_lr(5000, lr=3e-4, lr_final=0.0, start=0, steps=0) == 3e-4  # decay off


def test_resuming_a_traversed_run_with_a_fine_tuning_epsilon_starts_the_phase():
    """--resume RUN --fine-tune-eps E on a run that traversed without a fine-tuning epsilon:
    E applies from the next episode (the option is not silently ignored); a run that had the
    phase keeps the episode it started at."""
    from mjdrive.train.config import TrainConfig
    from mjdrive.train.runs.session import RunState, new_counters

    traversed = {**new_counters(), "episodes": 1600, "first_traversal_episode": 1250}
    state = RunState(TrainConfig(fine_tune_eps=-1.0))
    state.restore({"counters": dict(traversed)})
    assert state.sched.fine_tune_from is None and state.eps_now() > 0.01
    state = RunState(TrainConfig(fine_tune_eps=0.01))
    state.restore({"counters": dict(traversed)})
    assert state.counters["fine_tune_from"] == state.sched.fine_tune_from == 1601
    assert state.eps_now() == 0.01
    state = RunState(TrainConfig(fine_tune_eps=0.01))
    state.restore({"counters": {**traversed, "fine_tune_from": 1251}})
    assert state.sched.fine_tune_from == 1251
