"""``math`` functions elementwise over cars, with the bits of the scalar calls.

The rules (:mod:`mjdrive.rules`), the observation (:mod:`mjdrive.observation`) and the vector
env's physics (:mod:`mjdrive.vector.batch_physics`) run one code path for N cars and for one;
where it needs a transcendental function, it is :func:`map_float` of a ``math`` function, so
car i of N gets exactly the numbers of a car alone.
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
