"""The state S_t of ``mjdrive.observation.state``: one car's scalars (the single env's path,
in Python floats) give bit for bit the row that the batched numpy path (the vector env's)
gives the same car, for any readings, misses, NaNs and infinities included; and both read
as docs/TASK.md says (a miss or a reading past d_max reads 1, the speed is capped at 1, a
non-finite entry reads 0)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mjdrive.car import D_MAX, N_RAYS, STATE_DIM, V_MAX
from mjdrive.centerline import wrap_angle
from mjdrive.observation import state

special = st.sampled_from(
    [-1.0, 0.0, D_MAX, math.nextafter(D_MAX, math.inf), math.nextafter(D_MAX, 0.0), 1e300,
     math.nan, math.inf, -math.inf]
)  # fmt: skip
reading = st.one_of(special, st.floats(0.0, 2 * D_MAX))
coordinate = st.one_of(st.floats(-1e4, 1e4), st.sampled_from([math.nan, math.inf]))
car = st.tuples(
    st.lists(reading, min_size=N_RAYS, max_size=N_RAYS),
    coordinate,  # x
    coordinate,  # y
    st.floats(-10.0, 10.0),  # yaw
    st.floats(-1e4, 1e4),  # next checkpoint x
    st.floats(-1e4, 1e4),  # next checkpoint y
    st.one_of(st.floats(0.0, 3 * V_MAX), st.sampled_from([math.nan, math.inf])),  # speed
)


def _one(c) -> np.ndarray:
    ranges, x, y, yaw, nx, ny, speed = c
    return state(np.array(ranges), x, y, yaw, nx, ny, speed, D_MAX, V_MAX)


def _batch(cars) -> np.ndarray:
    ranges, *columns = zip(*cars, strict=True)
    x, y, yaw, nx, ny, speed = (np.array(col, dtype=np.float64) for col in columns)
    return state(np.array(ranges), x, y, yaw, nx, ny, speed, D_MAX, V_MAX)


@settings(max_examples=100, deadline=None)
@given(st.lists(car, min_size=1, max_size=7))
def test_one_car_gives_the_bits_of_its_row_in_a_batch(cars):
    batch = _batch(cars)
    assert batch.shape == (len(cars), STATE_DIM) and batch.dtype == np.float32
    for i, c in enumerate(cars):
        one = _one(c)
        assert one.shape == (STATE_DIM,) and one.dtype == np.float32
        assert one.tobytes() == batch[i].tobytes(), (c, one, batch[i])


@settings(max_examples=100, deadline=None)
@given(car)
def test_the_state_reads_as_documented(c):
    ranges, x, y, yaw, nx, ny, speed = c
    out = _one(c)
    assert np.isfinite(out).all()
    for r, value in zip(ranges, out[:N_RAYS], strict=True):
        if math.isnan(r):
            assert value == 0.0
        elif r < 0 or r >= D_MAX:  # a miss (-1) or a reading at or past d_max
            assert value == 1.0
        else:
            assert 0.0 <= value <= 1.0 and abs(value - r / D_MAX) < 1e-6
    v = speed / V_MAX
    assert out[N_RAYS] == (0.0 if math.isnan(v) else np.float32(min(v, 1.0)))
    heading_error = wrap_angle(yaw - math.atan2(ny - y, nx - x))  # eq. 7
    finite = math.isfinite(heading_error)
    assert out[N_RAYS + 1] == (np.float32(heading_error) if finite else 0.0)
    assert -math.pi <= out[N_RAYS + 1] <= math.pi


@settings(max_examples=100, deadline=None)
@given(car, st.sampled_from([D_MAX, 1.0, 3.0, 7.3, 45.0, 1e-3]))
def test_the_rays_are_float32_products_capped_at_one(c, d_max):
    """The rays read ``float32(reading) * float32(1 / d_max)``, capped at 1 (a miss or a
    reading past d_max taken as d_max first), for any ``d_max``: what numpy gives for the
    float32 rays times the Python float ``1 / d_max``, bit for bit."""
    ranges, x, y, yaw, nx, ny, speed = c
    out = state(np.array(ranges), x, y, yaw, nx, ny, speed, d_max, V_MAX)
    rays = np.array([d_max if r < 0 or r > d_max else r for r in ranges], dtype=np.float32)
    rays *= 1.0 / d_max
    np.minimum(rays, 1.0, out=rays)
    rays[~np.isfinite(rays)] = 0.0
    assert out[:N_RAYS].tobytes() == rays.tobytes()
