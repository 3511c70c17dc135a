"""``--start-priority``: the places where the last greedy evaluations failed, handed to the
training envs so that a share of their dynamic starts lies just before them.

After the first traversal, the greedy evaluations of a dynamic run fail mostly at a few late
hairpins while the training starts are uniform on the loop
(docs/notebook/2026-12-25-the-papers-protocol-seed-0.md, "Where the later evaluations
fail"). :class:`StartPriority` keeps the failure arcs (:func:`failure_arcs`: where each
drive that did not complete ended, ``start_arc_length + distance``) of the last
``--start-priority-window`` evaluations and, from the first traversal on, hands them to the
training vector env after every recorded evaluation
(``mjdrive.vector.TrackVectorEnv.set_start_focus``: the draw itself is the env's, from each
car's own random stream). The window is in ``checkpoint.pt``, so a resume hands the envs the
same arcs again.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any

__all__ = ["StartPriority", "failure_arcs", "FAILURE_ARCS"]

#: The key of an evaluation summary under which :meth:`Evaluator.evaluate
#: <mjdrive.train.policies.training_eval.Evaluator.evaluate>` hands the failure arcs of its
#: drives to ``record`` (which takes it out before the summary is logged or kept).
FAILURE_ARCS = "failure_arcs"


def failure_arcs(drives: list[dict]) -> list[float]:
    """Where each greedy drive that did not complete ended: its start's arc length plus the
    distance it drove (m; the env takes it modulo the loop length)."""
    out = []
    for d in drives:
        if not d["completed"]:
            arc = float(d.get("start_arc_length", 0.0)) + float(d["distance"])
            if math.isfinite(arc):
                out.append(arc)
    return out


class StartPriority:
    """The failure window of one run and its hand-over to the training envs.

    Args:
        cfg: the run's configuration (``start_priority`` > 0 and its window, lead, spread).
        envs: the training vector env; it must have ``set_start_focus(arcs, share, lead,
            spread)`` (``mjdrive.vector.TrackVectorEnv``).

    Raises:
        ValueError: the envs cannot take a start focus, or the lead and spread do not fit
            the track (named, with the fix).
    """

    def __init__(self, cfg, envs: Any) -> None:
        self.share = float(cfg.start_priority)
        self.lead, self.spread = float(cfg.start_priority_lead), float(cfg.start_priority_spread)
        self.envs = envs
        self.window: deque[list[float]] = deque(maxlen=int(cfg.start_priority_window))
        self.active = False
        """Whether the envs were handed the window (from the first traversal on)."""
        if not callable(getattr(envs, "set_start_focus", None)):
            raise ValueError(
                f"--start-priority {self.share} needs training envs that take a start focus "
                f"(mjdrive.vector.TrackVectorEnv.set_start_focus); {type(envs).__name__} "
                "does not: train on the mjdrive task without env_fn, or drop --start-priority"
            )
        try:  # checks the values against the track now, not at the first traversal
            envs.set_start_focus([], self.share, self.lead, self.spread)
        except ValueError as exc:
            raise ValueError(
                f"--start-priority-lead {self.lead:g} / --start-priority-spread "
                f"{self.spread:g}: {exc}"
            ) from None

    def arcs(self) -> list[float]:
        """The failure arcs of the window, oldest evaluation first."""
        return [a for evaluation in self.window for a in evaluation]

    def record(self, arcs: list[float], traversed: bool) -> int:
        """Add one evaluation's failure arcs; from the first traversal on (``traversed``),
        hand the window to the envs. Returns the arcs the envs now draw from (0 before)."""
        self.window.append([float(a) for a in arcs])
        if traversed:
            self._hand_over()
        return len(self.arcs()) if self.active else 0

    def _hand_over(self) -> None:
        self.envs.set_start_focus(self.arcs(), self.share, self.lead, self.spread)
        self.active = True

    def state_dict(self) -> dict:
        """The window, for ``checkpoint.pt``."""
        return {"window": [list(e) for e in self.window], "active": self.active}

    def load_state_dict(self, state: dict | None) -> None:
        """Restore :meth:`state_dict` (``None``: a checkpoint without one, an empty window)
        and hand the envs the window again if they had it."""
        if not state:
            return
        self.window.clear()
        self.window.extend([float(a) for a in e] for e in state["window"])
        if state.get("active"):
            self._hand_over()  # the envs start before the same failures again
