"""Argument checks for the public constructors: a bad value fails here, by name.

``mjdrive.suite.load``, the task factories, ``TrackTask`` and the Gymnasium ``TrackEnv`` pass
their arguments through these before anything reaches MuJoCo, so a wrong type or value gives
a ``ValueError`` that names the argument and says what it takes, not a deep traceback or a
silently coerced value (``True`` as a reward, ``"5"`` as a speed). ``ValueError`` for a wrong
type as well, as the task's other checks and :func:`mjdrive.car.validate_action` do: the
trainer turns one class of error into its "bad configuration" exit code.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["real", "optional_real", "integer", "mapping", "choice", "factor_range", "seed"]


def _is_real(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real(name: str, value: Any, *, minimum: float | None = None, positive: bool = False) -> float:
    """``value`` as a finite float.

    Args:
        name: the argument's name, for the message.
        value: what the caller passed.
        minimum: smallest allowed value (inclusive), if any.
        positive: require ``value > 0``.

    Returns:
        The float.

    Raises:
        ValueError: not a real number (a bool, a string, a sequence...), not finite, or out of
            range; the message names ``name``.
    """
    return _real(name, value, minimum, positive, "")


def optional_real(
    name: str, value: Any, *, minimum: float | None = None, positive: bool = False
) -> float | None:
    """:func:`real`, or ``None`` for ``None``."""
    return None if value is None else _real(name, value, minimum, positive, " or None")


def _real(name: str, value: Any, minimum: float | None, positive: bool, tail: str) -> float:
    if positive:
        what = "a positive number"
    elif minimum is not None:
        what = f"a number >= {minimum:g}"
    else:
        what = "a finite number"
    if not _is_real(value) or not math.isfinite(float(value)):
        raise ValueError(f"{name} must be {what}{tail}, got {value!r}")
    v = float(value)
    if (positive and v <= 0) or (minimum is not None and v < minimum):
        raise ValueError(f"{name} must be {what}{tail}, got {value!r}")
    return v


def integer(name: str, value: Any, *, minimum: int | None = None) -> int:
    """``value`` as an int (a bool or a float such as 2.0 is refused).

    Raises:
        ValueError: not an integer, or below ``minimum``; the message names ``name``.
    """
    what = f"an integer >= {minimum}" if minimum is not None else "an integer"
    if not isinstance(value, (int, np.integer)) or isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be {what}, got {value!r}")
    if minimum is not None and value < minimum:
        raise ValueError(f"{name} must be {what}, got {value!r}")
    return int(value)


def mapping(name: str, value: Any) -> dict:
    """``value`` (a mapping with string keys, or None) as a new dict.

    Raises:
        ValueError: anything else; the message names ``name``.
    """
    if value is None:
        return {}
    if not isinstance(value, Mapping) or not all(isinstance(k, str) for k in value):
        raise ValueError(f"{name} must be a dict of keyword arguments (or None), got {value!r}")
    return dict(value)


def choice(name: str, value: Any, choices: Sequence[str]) -> str:
    """``value`` if it is one of ``choices``.

    Raises:
        ValueError: anything else (any type); the message names ``name`` and the choices.
    """
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")
    return value


def factor_range(name: str, value: Any) -> tuple[float, float] | None:
    """``None`` or a ``(low, high)`` pair of factors with ``0 < low <= high``.

    Raises:
        ValueError: anything else; the message names ``name``.
    """
    if value is None:
        return None
    pair = (
        list(value)
        if isinstance(value, (Sequence, np.ndarray)) and not isinstance(value, str)
        else None
    )
    if pair is None or len(pair) != 2 or not all(_is_real(v) for v in pair):
        raise ValueError(f"{name} must be None or a (low, high) pair of factors, got {value!r}")
    lo, hi = float(pair[0]), float(pair[1])
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"{name} must satisfy 0 < low <= high, got {value!r}")
    return lo, hi


def seed(name: str, value: Any) -> Any:
    """``None``, an int seed in ``[0, 2**32)`` or a ``numpy.random.RandomState`` (dm_control's
    ``random`` argument), returned as given.

    Raises:
        ValueError: anything else; the message names ``name``.
    """
    if value is None or isinstance(value, np.random.RandomState):
        return value
    if (
        isinstance(value, (int, np.integer))
        and not isinstance(value, (bool, np.bool_))
        and 0 <= value < 2**32
    ):
        return value
    raise ValueError(
        f"{name} must be None, an integer seed in [0, 2**32) or a numpy.random.RandomState, "
        f"got {value!r}"
    )
