"""``math`` functions elementwise over cars, with the bits of the scalar calls.

The rules (:mod:`mjdrive.rules`), the observation (:mod:`mjdrive.observation`) and the vector
env's physics (:mod:`mjdrive.vector.batch_physics`) run one code path for N cars and for one;
where it needs a transcendental function, it is :func:`map_float` of a ``math`` function, so
car i of N gets exactly the numbers of a car alone. The ``*_car`` helpers take either one
car's scalars (plain Python, no numpy call) or arrays over cars.
"""

from __future__ import annotations

import numpy as np


def map_float(fn, *arrays):
    """``fn`` (a ``math`` function) elementwise, as a float64 array (scalars: one call).

    ``math`` calls the C library exactly as scalar code does; numpy's own transcendental
    kernels (SIMD on some CPUs) may differ in the last bit, and one bit is enough for two
    simulations to drift apart.
    """
    if not isinstance(arrays[0], np.ndarray):
        return fn(*arrays)
    n = len(arrays[0])
    return np.fromiter(map(fn, *(a.tolist() for a in arrays)), dtype=np.float64, count=n)


def where_car(cond, a, b):
    """``np.where`` over cars; for one car's scalars a plain ``if`` (no numpy call)."""
    if isinstance(cond, np.ndarray):
        return np.where(cond, a, b)
    return a if cond else b


def not_car(cond):
    """``np.logical_not`` over cars; for one car's bool a plain ``not``."""
    return np.logical_not(cond) if isinstance(cond, np.ndarray) else not cond


def is_one_car(rows) -> bool:
    """Whether ``rows`` is one car's int index (its arguments are scalars)."""
    return isinstance(rows, (int, np.integer))


def any_car(cond) -> bool:
    """Any car's ``cond``; ``count_nonzero`` is one C call where ``ndarray.any`` runs
    numpy's Python-level ``_methods`` (a few of these run every vector step)."""
    return bool(np.count_nonzero(cond)) if isinstance(cond, np.ndarray) else bool(cond)
