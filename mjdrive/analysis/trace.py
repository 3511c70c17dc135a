"""Step-by-step traces of evaluation episodes: what a policy saw and did before it crashed.

``mjdrive-eval --trace OUT.csv`` writes one row per control step. A row holds the car's state
at that step (pose, speed, arc length, the reward terms received on arriving there), what the
policy saw (the eight range readings in metres and the heading error of eq. 7, as observed,
noise included) and what it chose (the action, and for a DQN the Q-value of every action).
The last row of an episode is its end state: no observation, no action. Aggregate statistics
(``crash_map``) say *where* runs fail; a trace says *how*: whether the car braked, what its
sensors read, which action it preferred and by how much.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable
from typing import Any

import numpy as np

from mjdrive.car import ACTION_NAMES, N_RAYS
from mjdrive.car import D_MAX as DEFAULT_D_MAX
from mjdrive.evaluation import Policy
from mjdrive.rules import TERMS

__all__ = ["TRACE_COLUMNS", "TracingPolicy", "read_trace", "crash_approaches", "main"]

#: Range columns in ray order: 0 straight ahead, then every 45 degrees counter-clockwise
#: (2 left, 4 behind, 6 right), as the ``range_0..7`` sites of models/car.xml.
RANGE_COLUMNS = [f"range_{i}" for i in range(N_RAYS)]
REWARD_COLUMNS = list(TERMS)


TRACE_COLUMNS = [
    "episode",
    "step",
    "sim_time",
    "arc_length",
    "distance",
    "speed",
    "x",
    "y",
    "yaw",
    "heading_error",
    *RANGE_COLUMNS,
    "collision",
    "stalled",
    "goal",
    *REWARD_COLUMNS,
    "action",
    "action_name",
] + [f"q_{name}" for name in ACTION_NAMES]


class TracingPolicy(Policy):
    """Wraps an ``obs -> action`` policy (a :class:`~mjdrive.evaluation.Policy`) and records a
    :data:`TRACE_COLUMNS` row per step.

    Use it as the policy of :func:`mjdrive.evaluation.evaluate_policy` and pass
    :meth:`on_step` as (or call it from) that function's ``on_step`` hook. Q-values are
    recorded when the wrapped policy has a ``q_values(obs)`` method (``GreedyPolicy``).
    """

    def __init__(self, policy: Callable[[np.ndarray], int]) -> None:
        self.policy = policy
        self.d_max = math.nan
        self.rows: list[dict] = []
        self._episode = 0
        self._names = tuple(ACTION_NAMES)

    def reset(self) -> None:
        self._episode += 1
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    def on_step(self, env: Any, t: int) -> None:
        """Records the state after the reset (t = 0) or after step t."""
        d = env.task.diagnostics
        self.d_max = float(env.task.d_max)
        row: dict[str, Any] = {"episode": self._episode, "step": t}
        for key in ("sim_time", "arc_length", "distance", "speed", "x", "y", "yaw"):
            row[key] = float(d.get(key, math.nan))
        row.update(dict.fromkeys(["heading_error", *RANGE_COLUMNS], ""))
        for key in ("collision", "stalled", "goal"):
            row[key] = int(bool(d.get(key, False)))
        for key in REWARD_COLUMNS:
            row[key] = float(d.get(key, 0.0))
        row["action"] = row["action_name"] = ""
        row.update({f"q_{n}": "" for n in self._names})
        self.rows.append(row)

    def __call__(self, obs: np.ndarray) -> int:
        q = self.policy.q_values(obs) if hasattr(self.policy, "q_values") else None
        action = int(np.argmax(q)) if q is not None else int(self.policy(obs))
        if self.rows:
            row = self.rows[-1]
            state = np.asarray(obs, dtype=np.float64).reshape(-1)
            row["heading_error"] = float(state[9])
            row.update(zip(RANGE_COLUMNS, (state[:N_RAYS] * self.d_max).tolist(), strict=True))
            row["action"], row["action_name"] = action, self._names[action]
            if q is not None:
                row.update({f"q_{n}": float(v) for n, v in zip(self._names, q, strict=True)})
        return action

    def write_csv(self, path: str | os.PathLike) -> None:
        """Writes the rows recorded so far (folders are created)."""
        folder = os.path.dirname(os.path.abspath(path))
        os.makedirs(folder, exist_ok=True)
        with open(path, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=TRACE_COLUMNS)
            writer.writeheader()
            writer.writerows(self.rows)


def read_trace(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """A trace CSV as column arrays (numbers as float, ``action_name`` as str; no action: NaN)."""
    with open(path, newline="") as f:
        reader = csv.DictReader(f)
        if reader.fieldnames != TRACE_COLUMNS:
            raise ValueError(
                f"{path} is not an mjdrive-eval --trace file (its header differs "
                "from mjdrive.analysis.trace.TRACE_COLUMNS); write it again with "
                "mjdrive-eval --trace"
            )
        rows = list(reader)
    out: dict[str, np.ndarray] = {}
    for col in TRACE_COLUMNS:
        values = [r[col] for r in rows]
        if col == "action_name":
            out[col] = np.array(values, dtype=object)
        else:
            out[col] = np.array([float(v) if v != "" else math.nan for v in values])
    return out


def crash_approaches(
    trace: dict[str, np.ndarray], track=None, bin_m: float = 25.0, d_max: float = DEFAULT_D_MAX
) -> list[dict]:
    """For every episode that ended in a collision: how the car came to the wall.

    ``sighted_*`` describe the step at which the forward ray (``range_0``) last went from a
    miss (it reads ``d_max``, the task's ray cutoff) to a hit before the crash: how far ahead
    the wall first showed and how fast the car was then. ``label`` is the crash site's turn
    label (``crash_map``'s hairpin / corner / straight for its ``bin_m`` bin) when ``track``
    is given.
    """
    labels = None
    if track is not None:
        from .crash_bins import bin_edges, feature_labels

        labels, _ = feature_labels(track, bin_edges(track, bin_m))  # the bins of crash_map
    out = []
    for ep in np.unique(trace["episode"]):
        rows = np.flatnonzero(trace["episode"] == ep)
        end = rows[-1]
        if not trace["collision"][end]:
            continue
        acted = rows[:-1]
        front = trace["range_0"][acted]
        miss = np.flatnonzero(front >= d_max - 1e-3)
        first = miss[-1] + 1 if miss.size and miss[-1] + 1 < front.size else None
        rec = {
            "episode": int(ep),
            "arc_length": float(trace["arc_length"][end]),
            "speed_before_crash": float(trace["speed"][acted[-1]]) if acted.size else math.nan,
            "sighted_range": float(front[first]) if first is not None else math.nan,
            "sighted_speed": float(trace["speed"][acted[first]]) if first is not None else math.nan,
            "steps_sighted_to_crash": int(front.size - first) if first is not None else -1,
            "label": "",
        }
        if labels is not None:
            s = trace["arc_length"][end] % track.length
            rec["label"] = labels[min(int(s // bin_m), len(labels) - 1)]
        out.append(rec)
    return out


def main(argv: list[str] | None = None) -> int:
    """``python -m mjdrive.analysis.trace TRACE.csv [--track NAME]``: the crash approaches."""
    import argparse
    import sys

    p = argparse.ArgumentParser(
        description="How the car came to the wall, per crash, from an "
        "mjdrive-eval --trace file, with medians per turn label."
    )
    p.add_argument("trace", help="CSV written by mjdrive-eval --trace")
    p.add_argument("--track", default="paper", help="track the trace was driven on (labels)")
    p.add_argument(
        "--d-max",
        type=float,
        default=DEFAULT_D_MAX,
        help=f"the task's ray cutoff, m (default {DEFAULT_D_MAX:g})",
    )
    a = p.parse_args(argv)
    if not a.d_max > 0:
        print(
            f"trace: error: --d-max must be > 0 m (the task's ray cutoff), got {a.d_max}",
            file=sys.stderr,
        )
        return 2
    try:
        from mjdrive.centerline import load_track

        rows = crash_approaches(read_trace(a.trace), load_track(a.track), d_max=a.d_max)
    except (OSError, ValueError) as exc:
        print(f"trace: error: {exc}", file=sys.stderr)
        return 2
    print(
        "label      crashes  median: speed when the wall ahead first showed, its range, "
        "steps to the crash, speed a step before the crash"
    )
    for label in sorted({r["label"] for r in rows}):
        sel = [r for r in rows if r["label"] == label and r["steps_sighted_to_crash"] >= 0]
        if not sel:
            continue
        med = {
            k: float(np.median([r[k] for r in sel]))
            for k in (
                "sighted_speed",
                "sighted_range",
                "steps_sighted_to_crash",
                "speed_before_crash",
            )
        }
        print(
            f"{label or '-':<10} {len(sel):>7}  {med['sighted_speed']:.1f} m/s, "
            f"{med['sighted_range']:.1f} m, {med['steps_sighted_to_crash']:.0f} steps, "
            f"{med['speed_before_crash']:.1f} m/s"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
