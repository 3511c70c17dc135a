"""Issue #37: 200 procedural tracks at each of two difficulties are valid, and the scripted
driver laps each of a sample of 20 (slow: about 5 min of CPU; benchmarks/procgen_validity.py
prints the same figures). The fast suite checks a few tracks (tests/test_procedural.py)."""

from __future__ import annotations

import pytest

from benchmarks import procgen_validity


@pytest.mark.slow
@pytest.mark.parametrize("difficulty", ["easy", "hard"])
def test_200_tracks_are_valid_and_the_scripted_driver_laps_20(difficulty):
    r = procgen_validity.check(difficulty, tracks=200, drives=20, length=1500.0)
    assert r["valid"] == 200, r["problems"]
    assert r["driven"] == 20
    failed = [d for d in r["drives"] if not d["goal"] or d["collision"]]
    assert not failed, failed


def test_the_check_runs_on_a_few_short_tracks():
    r = procgen_validity.check("hard", tracks=3, drives=1, length=300.0)
    assert r["valid"] == 3 and not r["problems"]
    assert r["driven"] == 1 and r["reached_goal"] == 1
    assert r["min_radius_median"] == pytest.approx(2.97, abs=0.01)
