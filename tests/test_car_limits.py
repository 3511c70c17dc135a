"""The car's measured limits: below what the controller asks, level chassis, bounds that agree."""

import pytest

from mjdrive import speed_bound
from mjdrive.analysis import car_limits, lap_bound
from mjdrive.car import ACCELERATION, DECELERATION, LATERAL_ACCELERATION


@pytest.fixture(scope="module")
def limits():
    return car_limits.measure(12.0)


def test_the_car_achieves_less_than_the_controller_asks(limits):
    assert 2.0 < limits.acceleration < ACCELERATION
    assert 3.0 < limits.deceleration < DECELERATION
    assert 4.0 < limits.lateral_acceleration <= LATERAL_ACCELERATION * 1.02
    assert limits.from_speed == pytest.approx(12.0, abs=0.6)
    # a stop from v at the mean deceleration covers about v^2 / (2 a)
    expected = limits.from_speed**2 / (2 * limits.deceleration)
    assert limits.stopping_distance == pytest.approx(expected, rel=0.3)


def test_the_chassis_stays_level_so_the_rays_do(limits):
    # 0.5 deg tilts a 20 m ray by 17 cm; the rays sit 0.55 m up and the walls are 1 m high
    assert limits.max_pitch_deg < 0.5


def test_measured_lap_bound_is_slower_than_the_controller_bound(capsys):
    assert lap_bound.main(["oval", "--measured"]) == 0
    out = capsys.readouterr().out
    assert "measured by mjdrive.analysis.car_limits" in out
    measured = float(out.strip().splitlines()[-1].split()[2])
    assert measured * 60 > speed_bound.min_lap_time("oval")


def test_bad_speed_is_refused(capsys):
    with pytest.raises(ValueError, match="from_speed"):
        car_limits.straight_run(25.0)
    assert car_limits.main(["--from-speed", "0"]) == 2
    assert "from_speed" in capsys.readouterr().err
