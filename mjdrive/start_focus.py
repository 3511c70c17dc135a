"""Prioritised starts: a share of the dynamic-start draws put the car just before given arcs.

A trainer that knows where its greedy drives fail (the arcs of the track where they ended
without reaching the goal) can ask the dynamic start to put more of its training starts just
before those places, as prioritised level replay does for levels: with probability
``share`` a start draw is replaced by ``s = (arc - lead - U(0, spread)) mod length``, the arc
drawn uniformly from the given ones; the other draws stay as the task draws them.

:class:`StartFocus` holds the settings and makes the draw from the car's own random stream
(``Rules.draw_start`` calls it after its own draws, so a seed repeats a run); without a
focus (:func:`make_start_focus` returns ``None`` for share 0 or no arcs) ``draw_start`` draws
exactly what it draws without this module.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mjdrive import checks

__all__ = ["StartFocus", "make_start_focus", "DEFAULT_LEAD", "DEFAULT_SPREAD"]

#: Metres between an arc and the latest start put before it: on the paper track a few
#: hairpins of run-up, so that the car arrives at the failing section at speed.
DEFAULT_LEAD = 150.0
#: Metres before that over which those starts spread (not one pose repeated).
DEFAULT_SPREAD = 100.0


@dataclass(frozen=True)
class StartFocus:
    """Where and how often start draws go just before given arcs (see the module docstring).

    Attributes:
        arcs: ``(k,)`` arc lengths (m) in ``[0, length)``, k >= 1.
        share: Probability in (0, 1] that a draw is replaced.
        lead: How far before an arc (m) the latest replaced start lies.
        spread: The length (m) of the stretch before ``arc - lead`` the start is drawn from.
    """

    arcs: np.ndarray
    share: float
    lead: float
    spread: float

    def draw(self, random: np.random.RandomState, s: float, length: float) -> float:
        """The start arc length: ``s`` (the task's own draw) with probability ``1 - share``,
        else one just before an arc. Three draws from ``random`` when replaced, one else."""
        if random.uniform() >= self.share:
            return s
        arc = float(self.arcs[random.randint(len(self.arcs))])
        s = (arc - self.lead - random.uniform(0.0, self.spread)) % length
        return s if s < length else 0.0  # -1e-20 % length rounds to length


def make_start_focus(
    arcs, share, lead, spread, length: float, dynamic: bool = True
) -> StartFocus | None:
    """A checked :class:`StartFocus` on a track of ``length`` m, or ``None`` when nothing is
    replaced (``share`` 0 or no arcs).

    Args:
        arcs: Arc lengths (m) to start before, e.g. where greedy drives failed; taken modulo
            ``length`` (a start's arc plus the distance it drove is fine).
        share: Probability in [0, 1] that a start draw is replaced.
        lead: Metres (>= 0) between the latest replaced start and its arc.
        spread: Metres (>= 0) over which the replaced starts spread before that.
        length: The track's loop length (m).
        dynamic: Whether the task draws its starts (the dynamic start); a fixed start has no
            draws to replace.

    Raises:
        ValueError: a fixed-start task, or an argument of the wrong type or out of range
            (named, with the fix).
    """
    if not dynamic:
        raise ValueError(
            "a start focus replaces dynamic-start draws; the fixed_start task draws none: "
            "use the dynamic_start task (mjdrive-train --start dynamic)"
        )
    share = checks.real("start focus share (a probability)", share, minimum=0)
    if share > 1:
        raise ValueError(f"start focus share={share} is a probability; use a value in [0, 1]")
    lead = checks.real("start focus lead (m)", lead, minimum=0)
    spread = checks.real("start focus spread (m)", spread, minimum=0)
    if lead + spread >= length:
        raise ValueError(
            f"start focus lead + spread = {lead + spread:g} m must be shorter than the track "
            f"({length:g} m); use a shorter lead or spread"
        )
    try:
        values = np.array(arcs, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(
            f"start focus arcs must be a sequence of arc lengths (m), got {arcs!r}"
        ) from None
    if not np.all(np.isfinite(values)):
        raise ValueError(f"start focus arcs must be finite arc lengths (m), got {values.tolist()}")
    if share == 0 or len(values) == 0:
        return None
    values = values % length
    values[values >= length] = 0.0
    return StartFocus(values, share, lead, spread)
