"""CPU affinity of the actor-learner: the learner process gets a core of its own.

With ``--mode async`` and a learner process on a machine of C >= 2 cores (Linux), the learner
is pinned to the last core this process may use and the actor, with its env threads, to the
other C - 1 (``--pin-learner``, on by default). Left to the scheduler, the learner, the actor
and its env threads moved between the cores, and each update and env step paid for the caches
they found cold (``benchmarks/train_speed.py --no-pin-learner`` measures the switch; the
figures are in docs/TRAINING.md, "Throughput"). Background evaluations stay free to run on
any core. A speed switch like those of :mod:`mjdrive.train.agent.fast_paths`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

__all__ = ["CoreSplit", "allowed_cores", "learner_split", "pin_this_thread"]


@dataclass(frozen=True)
class CoreSplit:
    """Which cores the actor (and its env threads) and the learner process run on."""

    actor: frozenset[int]
    learner: frozenset[int]
    all: frozenset[int]
    """Every core this process was allowed before the split (restored afterwards)."""


def allowed_cores() -> frozenset[int] | None:
    """The cores the calling thread may run on, or ``None`` where the OS does not say
    (``os.sched_getaffinity`` is Linux only)."""
    if not hasattr(os, "sched_getaffinity"):
        return None
    return frozenset(os.sched_getaffinity(0))


def learner_split(cores: frozenset[int] | None) -> CoreSplit | None:
    """The learner on the highest of ``cores``, the actor on the others; ``None`` (no
    pinning) with fewer than two cores or none known."""
    if cores is None or len(cores) < 2:
        return None
    learner = max(cores)
    return CoreSplit(actor=frozenset(cores - {learner}), learner=frozenset({learner}), all=cores)


def pin_this_thread(cores: frozenset[int] | None) -> None:
    """Run the calling thread (and the threads and processes it starts from now on) on
    ``cores``; ``None`` leaves it as it is. On Linux ``sched_setaffinity(0, ...)`` sets the
    calling thread only, so threads started before keep their own."""
    if cores is not None and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, cores)
