"""The numbers of :mod:`mjdrive.analysis.crash_map`: per bin of track, how many episodes
entered it and how many crashed (or stalled) there, the bins' hazards and feature labels,
greedy episodes of a policy as the same rows, and which wall a turn's crashes hit.

A bin's hazard is its failures over its entries under the policy that drove the episodes
(with its eps, for training episodes); the product of ``1 - hazard`` over the bins from the
start to the goal estimates the chance that one episode from the fixed start gets through.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from mjdrive.centerline import Track

__all__ = [
    "FEATURES",
    "LABEL_MARGIN_M",
    "CrashMap",
    "bin_edges",
    "feature_labels",
    "crash_map",
    "greedy_episodes",
    "crash_sides",
]

#: Bin labels by the total absolute heading change of the centerline within the bin plus
#: ``LABEL_MARGIN_M`` on each side (so a hairpin on a bin edge labels both bins).
FEATURES = (("hairpin", 150.0), ("corner", 30.0), ("straight", 0.0))
LABEL_MARGIN_M = 10.0


@dataclass
class CrashMap:
    """Per-bin counts of a set of training episodes (see the module docstring)."""

    bin_m: float
    edges: np.ndarray  # bin edges, arc length (m), len = n_bins + 1
    labels: list[str]  # feature label per bin
    turn_deg: np.ndarray  # absolute heading change per labelled window (degrees)
    entries: np.ndarray  # episodes that drove into (or started in) each bin
    crashes: np.ndarray  # episodes that ended by a collision in each bin
    stalls: np.ndarray  # episodes that ended by the stall rule in each bin
    episodes: int

    @property
    def hazard(self) -> np.ndarray:
        """Failures (collision or stall) per entry, per bin; NaN where nothing entered."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.where(self.entries > 0, (self.crashes + self.stalls) / self.entries, np.nan)

    def traversal_probability(self, until_m: float) -> float:
        """Product of (1 - hazard) over the bins in [0, until_m); NaN if a bin has no data."""
        n = int(np.searchsorted(self.edges, until_m, side="left"))
        h = self.hazard[: max(n, 1)]
        if np.isnan(h).any():
            return math.nan
        return float(np.prod(1.0 - h))

    def by_feature(self) -> dict[str, dict[str, float]]:
        """Per feature label: bins, share of all failures, mean hazard, survival of them all."""
        fails = self.crashes + self.stalls
        total = max(int(fails.sum()), 1)
        out = {}
        h = self.hazard
        for name, _ in FEATURES:
            idx = np.array([lab == name for lab in self.labels])
            if not idx.any():
                continue
            hz = h[idx]
            known = hz[~np.isnan(hz)]
            out[name] = {
                "bins": int(idx.sum()),
                "failures": int(fails[idx].sum()),
                "failure_share": float(fails[idx].sum() / total),
                "mean_hazard": float(known.mean()) if known.size else math.nan,
                "survival": float(np.prod(1.0 - known)) if known.size else math.nan,
            }
        return out


def bin_edges(track: Track, bin_m: float) -> np.ndarray:
    """Edges of the ``bin_m`` bins along the whole loop (the last bin may be shorter)."""
    n_bins = max(1, int(math.ceil(track.length / bin_m)))
    return np.minimum(np.arange(n_bins + 1) * bin_m, track.length)


def feature_labels(track: Track, edges: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Label each bin [edges[i], edges[i+1]) by the turn of the centerline around it."""
    labels, turns = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        s = np.arange(a - LABEL_MARGIN_M, b + LABEL_MARGIN_M, 0.5)
        h = np.unwrap(track.heading_at(s))
        turn = float(np.degrees(np.abs(np.diff(h)).sum()))
        turns.append(turn)
        labels.append(next(name for name, lo in FEATURES if turn >= lo))
    return labels, np.array(turns)


def crash_map(episodes: list[dict[str, str]], track: Track, bin_m: float = 25.0) -> CrashMap:
    """Counts entries, crashes and stalls per bin for ``metrics.csv`` rows.

    A row needs ``start_arc_length``, ``distance``, ``collision`` and ``r_col`` (a stall pays
    r_col without a collision). The episode covers arc length [start, start + distance]
    (wrapping around the loop); it ended where that interval ends.
    """
    if not bin_m > 0:
        raise ValueError(f"bin_m must be > 0 m, got {bin_m!r}")
    length = track.length
    edges = bin_edges(track, bin_m)
    n_bins = len(edges) - 1
    labels, turns = feature_labels(track, edges)
    entries = np.zeros(n_bins, dtype=np.int64)
    crashes = np.zeros(n_bins, dtype=np.int64)
    stalls = np.zeros(n_bins, dtype=np.int64)
    for row in episodes:
        try:
            s0 = float(row["start_arc_length"]) % length
            d = max(float(row["distance"]), 0.0)
            collided = str(row["collision"]).strip() not in ("0", "0.0", "", "False", "false")
            failed = collided or float(row["r_col"] or 0.0) < 0.0
        except (KeyError, ValueError) as exc:
            raise ValueError(f"a metrics.csv row lacks a readable {exc} field: {row}") from None
        first = int(s0 // bin_m)
        last = int((s0 + min(d, length - 1e-9)) // bin_m)  # unwrapped bin index
        idx = np.arange(first, last + 1) % n_bins
        entries[np.unique(idx)] += 1
        if failed:
            end = last % n_bins
            if collided:
                crashes[end] += 1
            else:
                stalls[end] += 1
    return CrashMap(bin_m, edges, labels, turns, entries, crashes, stalls, len(episodes))


def greedy_episodes(
    policy_fn, track: str, n: int, *, seed: int = 0, task_kwargs: dict | None = None
) -> list[dict]:
    """``n`` greedy episodes of ``policy_fn`` from dynamic starts, as crash-map rows.

    Each row has the fields :func:`crash_map` reads (``r_col`` is -1 for a collision or a
    stall) plus the end of the drive: ``x``, ``y``, ``speed`` (m/s, the step before the end:
    the impact speed of a collision), ``stalled`` and ``completed``.
    """
    from mjdrive.evaluation import evaluate_policy, make_env

    if n < 1:
        raise ValueError(f"need at least 1 greedy episode, got {n}")
    speeds: deque[float] = deque(maxlen=2)  # the last two steps' speeds of the episode

    def record(env, t: int) -> None:
        if t == 0:
            speeds.clear()
        speeds.append(float(env.task.diagnostics.get("speed", 0.0)))

    env = make_env(track, "dynamic", task_kwargs, None, seed)
    rows = []
    try:
        for _ in range(n):
            r = evaluate_policy(policy_fn, env=env, episodes=1, on_step=record)[0]
            failed = r["collision"] or r["stalled"]
            rows.append(
                {
                    "start_arc_length": r["start_arc_length"],
                    "distance": r["distance"],
                    "collision": int(r["collision"]),
                    "r_col": -1.0 if failed else 0.0,
                    "completed": int(r["completed"]),
                    "stalled": int(r["stalled"]),
                    "x": float(r["x"][-1]),
                    "y": float(r["y"][-1]),
                    "speed": speeds[0],
                }
            )
    finally:
        env.close()
    return rows


def crash_sides(rows: list[dict], track: Track, cm: CrashMap) -> dict[str, dict]:
    """Per feature label: collisions on the turn's inner / outer wall and the impact speeds.

    A crash's side is the sign of its lateral offset from the centerline relative to the
    direction the centerline turns within 10 m of it (left offset in a left turn = inner).
    """
    out: dict[str, dict] = {}
    for row in rows:
        if not int(row["collision"]):
            continue
        s, lateral = track.project(float(row["x"]), float(row["y"]))
        b = min(int(s // cm.bin_m), len(cm.labels) - 1)
        label = cm.labels[b]
        h = np.unwrap(track.heading_at(np.arange(s - LABEL_MARGIN_M, s + LABEL_MARGIN_M, 0.5)))
        turn = float(h[-1] - h[0])
        entry = out.setdefault(label, {"inner": 0, "outer": 0, "speeds": []})
        if label != "straight" and abs(turn) > 1e-3:
            entry["inner" if turn * lateral > 0 else "outer"] += 1
        entry["speeds"].append(float(row["speed"]))
    for entry in out.values():
        sp = entry.pop("speeds")
        entry.update(collisions=len(sp), mean_speed=float(np.mean(sp)), max_speed=float(np.max(sp)))
    return out
