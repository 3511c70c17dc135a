"""mjdrive.analysis.lap_profile: where a lap's time goes, per track feature."""

import json

import numpy as np
import pytest

from mjdrive.analysis.lap_profile import bound_profile, drive_lap, feature_table, main
from mjdrive.car import ACTION_NAMES
from mjdrive.centerline import load_track
from mjdrive.speed_bound import min_lap_time


@pytest.fixture(scope="module")
def scripted_oval():
    return drive_lap("scripted", "oval", "scripted")


def test_a_completed_lap_accounts_for_every_step_and_the_whole_bound(scripted_oval):
    lap, track = scripted_oval, load_track("oval")
    assert lap.completed and lap.distance == pytest.approx(track.goal_s, abs=1.0)
    rows = feature_table(lap, track, bound_profile(track))
    assert sum(r["steps"] for r in rows) == len(lap.action)
    assert sum(r["time_s"] for r in rows) == pytest.approx(lap.lap_min * 60, abs=lap.dt)
    # the bound over the bins the lap drove is the whole start-to-goal bound
    assert sum(r["bound_time_s"] for r in rows) == pytest.approx(min_lap_time(track), rel=1e-3)
    for r in rows:
        assert r["time_lost_s"] > 0  # nobody beats the bound
        assert sum(r["actions"].values()) == pytest.approx(1.0)
    # the scripted driver never turns in place or reverses on the oval
    assert all(r["in_place"] == 0 and r["reverse"] == 0 for r in rows)


def test_a_policy_that_only_brakes_is_all_brake_and_reaches_little():
    track = load_track("oval")
    lap = drive_lap(lambda obs: ACTION_NAMES.index("brake"), "oval", "brake", time_limit=20.0)
    assert not lap.completed and lap.distance < 5.0
    rows = feature_table(lap, track, bound_profile(track))
    driven = [r for r in rows if r["steps"]]
    assert driven and all(r["brake"] == 1.0 for r in driven)
    # the bound is only counted over the metres the lap reached
    assert sum(r["bound_time_s"] for r in rows) < 0.2 * min_lap_time(track)


def test_a_continuous_policy_is_refused_by_name():
    with pytest.raises(ValueError, match="discrete"):
        drive_lap(lambda obs: np.zeros(2), "oval", "cont", time_limit=1.0)


def test_the_command_writes_its_tables_and_refuses_bad_input(tmp_path, capsys):
    out = tmp_path / "lap.json"
    assert main(["--track", "oval", "--json", str(out)]) == 0
    data = json.loads(out.read_text())
    assert [lap["label"] for lap in data["laps"]] == ["scripted"]
    assert data["laps"][0]["completed"] and data["bound_lap_min"] == pytest.approx(
        min_lap_time("oval") / 60, rel=1e-3
    )
    assert main(["--track", "oval", "--policy", "pretrained:nope"]) == 2
    assert "no pretrained policy named 'nope'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--track", "oval", "--bin-m", "0"])
