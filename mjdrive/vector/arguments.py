"""What a caller passes to ``TrackVectorEnv``, checked: counts, seeds, actions, masks.

Each check returns the value in the form the env uses, or raises the error that says what is
wrong and what to pass instead; :mod:`mjdrive.vector.env` holds the env itself.
"""

from __future__ import annotations

import numbers
import os

import numpy as np

from mjdrive.car import ACTION_NAMES, N_ACTIONS


def check_count(name: str, value, what: str) -> int:
    """``value`` as an int >= 1 (``what`` says what it counts in the error)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an int >= 1 ({what}), got {value!r}")
    if value < 1:
        raise ValueError(f"{name} must be >= 1 ({what}), got {value}")
    return int(value)


def cpu_count() -> int:
    """CPU cores this process may use."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def seeds(seed, n: int) -> list:
    """``reset(seed=...)`` as one seed (or ``None``) per car."""
    if seed is None:
        return [None] * n
    if isinstance(seed, numbers.Integral) and not isinstance(seed, bool):
        return [int(seed) + i for i in range(n)]
    if isinstance(seed, (list, tuple, np.ndarray)):
        if len(seed) != n:
            raise ValueError(f"a list of seeds needs one per car ({n}), got {len(seed)}")
        return [None if s is None else int(s) for s in seed]
    raise TypeError(f"seed must be None, an int or a list of {n} ints, got {seed!r}")


def reset_mask(options: dict, n: int, started: bool) -> np.ndarray:
    """``options["reset_mask"]`` checked: a bool ``(n,)`` array with a True (all True
    before the first reset)."""
    mask = np.asarray(options["reset_mask"])
    if mask.shape != (n,) or mask.dtype != np.bool_ or not mask.any():
        raise ValueError(
            f"options['reset_mask'] must be a bool array of shape ({n},) with at least "
            f"one True, got {mask!r}"
        )
    if not started and not mask.all():
        raise ValueError("the first reset() must reset every car (no reset_mask)")
    return mask


def car_index(i, n: int) -> int:
    """``render_env_index`` checked: an int in ``0..n-1``."""
    if isinstance(i, bool) or not isinstance(i, numbers.Integral) or not 0 <= int(i) < n:
        raise ValueError(f"render_env_index must be an int in 0..{n - 1}, got {i!r}")
    return int(i)


def discrete_actions(actions, n: int) -> np.ndarray:
    """``actions`` as ``(n,)`` ints in ``0..6``, or a ValueError saying what is wrong."""
    arr = np.asarray(actions)
    if arr.shape != (n,):
        raise ValueError(
            f"actions must be one integer in 0..{N_ACTIONS - 1} per car, shape ({n},), got "
            f"shape {arr.shape}"
        )
    kind = arr.dtype.kind
    if kind in "iu":
        ints = arr
    elif kind == "f" and (np.mod(arr, 1) == 0).all():  # 2.0 is fine, 2.5 and NaN are not
        ints = arr.astype(np.int64)
    else:
        raise ValueError(f"actions must be integers in 0..{N_ACTIONS - 1}, got {arr!r}")
    if ints.min() < 0 or ints.max() >= N_ACTIONS:
        i = int(np.argmax((ints < 0) | (ints >= N_ACTIONS)))
        raise ValueError(
            f"action {ints[i]} of car {i} is out of range: the {N_ACTIONS} actions are "
            f"0..{N_ACTIONS - 1} ({', '.join(ACTION_NAMES)})"
        )
    return ints
