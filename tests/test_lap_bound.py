"""The lap-time lower bound (mjdrive.speed_bound): analytic speed profiles, the scripted lap."""

from __future__ import annotations

import numpy as np
import pytest

from mjdrive import speed_bound as lap_bound
from mjdrive.analysis.lap_bound import main as lap_bound_main


def test_straight_from_rest_accelerates_then_cruises():
    ds = 0.01
    v = lap_bound.speed_profile(
        np.zeros(10_001), ds, top_speed=20, acceleration=5, deceleration=8, lateral_acceleration=6
    )  # 100 m straight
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
    v = lap_bound.speed_profile(
        k, ds, top_speed=20, acceleration=5, deceleration=8, lateral_acceleration=6
    )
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


def test_curvature_of_the_polyline_arcs_is_one_over_the_radius():
    # The oval's half circles are r = 15 m arcs of 3.9 m segments; the paper's hairpins r = 3 m.
    from mjdrive.centerline import load_track

    _, k = lap_bound.centerline_curvature(load_track("oval"))
    assert np.percentile(k, 90) == pytest.approx(1 / 15, rel=0.02)
    assert k.max() == pytest.approx(1 / 15, rel=0.02)
    _, k = lap_bound.centerline_curvature(load_track("paper"))
    assert k.max() == pytest.approx(1 / 3, rel=0.03)


def test_oval_bound_matches_the_hand_computed_lap():
    # From rest: 40 m straight (accelerate, brake to sqrt(6 * 15)), a 15 m half circle at
    # that speed, the second straight (up and down again), the second half circle.
    v_c = np.sqrt(6 * 15)

    def straight(v0):  # fastest 40 m from v0 to v_c: accelerate at 5, brake at 8
        s_acc = (16 * 40 + v_c**2 - v0**2) / (10 + 16)
        v_peak = np.sqrt(v0**2 + 10 * s_acc)
        return (v_peak - v0) / 5 + (v_peak - v_c) / 8

    arc = np.pi * 15 / v_c
    expected = straight(0.0) + arc + straight(v_c) + arc
    assert lap_bound.min_lap_time("oval") == pytest.approx(expected, rel=0.03)


def test_cli_names_an_unknown_track(capsys):
    assert lap_bound_main(["no_such_track"]) == 2
    assert "unknown track 'no_such_track'" in capsys.readouterr().err


def test_a_drive_from_partway_round_is_bounded_over_its_own_arc():
    # From the fixed start the drive is the whole lap; from halfway it is the rest of it, and
    # the two halves of the loop (each from rest) take at least the lap from rest.
    from mjdrive.centerline import load_track

    track = load_track("oval")
    lap = lap_bound.drive_bound_seconds(track, 0.0)
    assert lap == pytest.approx(lap_bound.min_lap_time(track))
    half = track.goal_s / 2
    rest = lap_bound.drive_bound_seconds(track, half)
    assert 0.4 * lap < rest < 0.7 * lap
    # a start just past the goal drives (nearly) the whole loop again
    assert lap_bound.drive_bound_seconds(track, track.goal_s + 1.0) > 0.9 * lap
