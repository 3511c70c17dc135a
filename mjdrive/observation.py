"""The state S_t of eq. 4-8, as float32: the eight ranges / d_max, the speed / v_max and the
heading error to the next checkpoint (docs/TASK.md, *State*), for N cars or one.

:meth:`mjdrive.rules.Rules.state` calls :func:`state` with what it holds (each car's next
checkpoint and speed, the range noise already applied); nothing here keeps any state.
"""

from __future__ import annotations

import functools
import math
from typing import cast

import numpy as np

from mjdrive.car import N_RAYS, STATE_DIM
from mjdrive.centerline import wrap_angle
from mjdrive.elementwise import map_float


def state(ranges, x, y, yaw, next_x, next_y, speed, d_max: float, v_max: float) -> np.ndarray:
    """``(n, 10)`` float32 states S_t of n cars, or ``(10,)`` for one car's scalars.

    Args:
        ranges: ``(n, 8)`` rangefinder readings (m; -1 = no wall in sight), ``(8,)`` for one.
        x, y, yaw: The car pose: ``(n,)`` arrays, or one car's floats.
        next_x, next_y: The next checkpoint not yet passed (m), the same way.
        speed: The speed over the last control step (m/s, eq. 5), the same way.
        d_max: The rangefinder cutoff (m): a miss or a reading beyond reads 1.
        v_max: The speed normalisation (m/s): faster reads 1.

    The float64 part (a miss at d_max, the capped speed, the heading error of eq. 7) is
    made per car, then the rays are scaled in float32 as one block; a non-finite entry
    reads 0. One car's scalars take the same steps in Python floats and one conversion:
    a dozen numpy calls on ten numbers cost more than the arithmetic (the single env runs
    this every step).
    """
    if isinstance(x, np.ndarray):
        out = np.empty((len(x), STATE_DIM), dtype=np.float32)
        with np.errstate(invalid="ignore"):
            heading = map_float(math.atan2, next_y - y, next_x - x)
            out[:, :N_RAYS] = np.where((ranges < 0) | (ranges > d_max), d_max, ranges)
            v = speed / v_max
            out[:, N_RAYS] = np.where(1.0 < v, 1.0, v)
            out[:, N_RAYS + 1] = wrap_angle(yaw - heading)
    else:
        heading = math.atan2(next_y - y, next_x - x)
        v = speed / v_max
        values = [d_max if r < 0 or r > d_max else r for r in ranges.tolist()]
        values += (1.0 if 1.0 < v else v, wrap_angle(yaw - heading))
        out = np.array(values, dtype=np.float32)
    scale, cap = _ray_scale(d_max)
    out *= scale  # the rays by 1 / d_max in float32, the dtype of the state; the rest by 1
    np.minimum(out, cap, out=out)  # d_max * (1 / d_max) can round to 1 + 1 ulp
    if out.ndim == 1:  # one car: its ten numbers checked in Python
        values_1d = cast("list[float]", out.tolist())  # one car: a flat list
        finite = all(map(math.isfinite, values_1d))
    else:
        finite = bool(np.isfinite(out).all())
    if not finite:
        out[~np.isfinite(out)] = 0.0
    return out


@functools.lru_cache(maxsize=8)
def _ray_scale(d_max: float) -> tuple[np.ndarray, np.ndarray]:
    """The factors and caps of a state's entries as float32 rows: ``1 / d_max`` and 1 for
    the rays, 1 and inf for the speed and heading (a product by 1 and a minimum with inf
    leave a float32 as it is, NaN included).

    Whole rows against the state, not a Python float against the rays' slice: a Python
    scalar in a ufunc costs numpy a conversion and a dtype resolution per call, a few times
    the arithmetic of ten numbers (:func:`state` runs every step). The factor is the float32
    of ``1.0 / d_max``, as numpy makes it from the Python float, so the bits are the same.
    """
    scale = np.ones(STATE_DIM, dtype=np.float32)
    scale[:N_RAYS] = 1.0 / d_max
    cap = np.full(STATE_DIM, np.inf, dtype=np.float32)
    cap[:N_RAYS] = 1.0
    scale.flags.writeable = cap.flags.writeable = False
    return scale, cap
