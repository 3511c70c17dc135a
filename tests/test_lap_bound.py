"""The lap-time lower bound: analytic speed profiles, and the bound under the scripted lap."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive import lap_bound


def test_straight_from_rest_accelerates_then_cruises():
    ds = 0.01
    v = lap_bound.speed_profile(np.zeros(10_001), ds, top_speed=20, acceleration=5,
                                deceleration=8, lateral_acceleration=6)  # 100 m straight
    s = np.arange(v.size) * ds
    assert v[0] == 0 and v[-1] == pytest.approx(20)
    assert v[2000] == pytest.approx(np.sqrt(2 * 5 * 20), rel=1e-3)  # v^2 = 2 a s
    assert s[np.argmax(v >= 20 - 1e-9)] == pytest.approx(40, abs=0.02)  # 20^2 / (2 * 5)
    t = np.sum(ds / np.maximum(0.5 * (v[1:] + v[:-1]), 1e-9))
    assert t == pytest.approx(4 + 60 / 20, rel=1e-3)  # 4 s to 40 m, then 60 m at 20 m/s


def test_brakes_in_time_for_a_corner():
    ds = 0.01
    k = np.zeros(10_001)
    k[8000:] = 1 / 3  # an r = 3 m turn from 80 m on
    v = lap_bound.speed_profile(k, ds, top_speed=20, acceleration=5, deceleration=8,
                                lateral_acceleration=6)
    assert v[8000:].max() == pytest.approx(np.sqrt(6 * 3))  # corner speed sqrt(a_lat r)
    # braking from 20 m/s to sqrt(18) at 8 m/s^2 takes (400 - 18) / 16 = 23.9 m
    assert v[8000 - 2390 - 20] == pytest.approx(20)
    assert v[8000 - 2390 + 20] < 20


def test_bound_is_below_the_scripted_lap_and_above_top_speed_time():
    # The scripted driver laps the oval in 0.45 min (docs/TRACKS.md); no drive can beat the
    # bound, and the bound cannot beat the whole lap at top speed.
    t = lap_bound.min_lap_time("oval")
    assert 174.0 / 20.0 < t < 0.45 * 60


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="deceleration must be > 0"):
        lap_bound.speed_profile(np.zeros(5), 0.1, deceleration=0)
    with pytest.raises(ValueError, match="1-D array"):
        lap_bound.speed_profile(np.zeros(1), 0.1)
