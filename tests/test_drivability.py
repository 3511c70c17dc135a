"""The drivability proof: a scripted controller drives the paper track start to goal."""

import pytest

from mjdrive.controllers import drive


@pytest.mark.parametrize("track", ["oval", pytest.param("paper", marks=pytest.mark.slow)])
def test_scripted_controller_reaches_the_goal_without_collision(track):
    result = drive(track)
    assert result["goal"] and not result["collision"], result
    print(f"{track}: lap {result['lap_minutes']:.2f} sim min, {result['distance']:.0f} m")
    if track == "paper":
        assert result["distance"] == pytest.approx(6845, rel=0.005)
        assert 3 < result["lap_minutes"] < 30
