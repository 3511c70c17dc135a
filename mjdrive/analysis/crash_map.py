"""Where along the track a run's episodes end, and what that implies for a full traversal.

A traversal needs every part of the track driven without a crash in one episode, so the
question after a run that never finished is *where* it fails. From ``metrics.csv`` (each
training episode's start arc length, distance and how it ended) this counts, per bin of
track, how many episodes entered the bin and how many crashed (or stalled) in it. Their
ratio is the bin's hazard under the training policy (with its eps); the product of
``1 - hazard`` over the bins from the start to the goal estimates the chance that one
episode from the fixed start gets through. Bins are labelled by how sharply the track turns
there, so the table says which kind of feature the crashes come from. ``eval.csv`` adds
where the greedy fixed-start evaluations ended.

With ``--greedy N`` the map is of the run's ``best.pt`` driving greedily (no eps) from N
starts of the dynamic-start distribution instead: the hazard of the policy one would deploy,
and for each crash at a turn whether the car hit the turn's inner or outer wall, and how fast.

    python -m mjdrive.analysis.crash_map runs/paper-dynamic-s0 --last-episodes 3000
    python -m mjdrive.analysis.crash_map runs/paper-dynamic-s0 --greedy 300
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjdrive.centerline import Track, TrackError, load_track
from mjdrive.run_folder import read_rows

__all__ = [
    "FEATURES",
    "CrashMap",
    "feature_labels",
    "crash_map",
    "greedy_episodes",
    "crash_sides",
    "main",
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


def _run_config(run: Path) -> tuple[dict, Track]:
    """A run folder's saved config (empty if none) and the track it trained on."""
    config = (
        json.loads((run / "config.json").read_text()) if (run / "config.json").is_file() else {}
    )
    return config, load_track(config.get("track", "paper"))


def _report_greedy(run: Path, n: int, seed: int, bin_m: float, top: int) -> dict:
    from mjdrive.evaluation import load_policy

    config, track = _run_config(run)
    policy = load_policy(run)
    rows = greedy_episodes(
        policy,
        config.get("track", "paper"),
        n,
        seed=seed,
        task_kwargs=config.get("task_kwargs") or {},
    )
    cm = crash_map(rows, track, bin_m)
    goal = track.goal_s or track.length
    fails = cm.crashes + cm.stalls
    print(
        f"{run.name}: best.pt greedy from {n} dynamic starts (seed {seed}) on "
        f"{track.name!r}, bins of {bin_m:g} m"
    )
    done = sum(r["completed"] for r in rows)
    print(
        f"  episodes reaching the goal without a collision: {done}; failures: "
        f"{int(cm.crashes.sum())} collisions, {int(cm.stalls.sum())} stalls; mean distance "
        f"{np.mean([float(r['distance']) for r in rows]):.0f} m"
    )
    p = cm.traversal_probability(goal)
    known = cm.entries[: int(np.searchsorted(cm.edges, goal, side="left"))] > 0
    print(
        f"  P(traversal from the fixed start) ~ {p:.3g}"
        + ("" if known.all() else f" (- : {int((~known).sum())} bins never entered)")
    )
    feats = cm.by_feature()
    sides = crash_sides(rows, track, cm)
    print(
        "  feature   bins  failures  share  mean hazard  collisions: inner / outer wall, "
        "impact speed mean / max (m/s)"
    )
    for name, f in feats.items():
        sd = sides.get(name, {})
        side = f"{sd.get('inner', 0)} / {sd.get('outer', 0)}" if name != "straight" else "-"
        speed = f"{sd['mean_speed']:.1f} / {sd['max_speed']:.1f}" if sd else "-"
        print(
            f"  {name:<9} {f['bins']:>4}  {f['failures']:>8}  {f['failure_share']:>5.0%}  "
            f"{f['mean_hazard']:>11.3f}  {side:>11}  {speed}"
        )
    h = np.where(cm.entries >= 3, np.nan_to_num(cm.hazard, nan=-1.0), -1.0)
    order = [i for i in np.argsort(-h)[:top] if fails[i] > 0]
    print("  the most dangerous bins entered >= 3 times: arc length (m), label, entries, hazard")
    for i in order:
        print(
            f"    {cm.edges[i]:7.0f}-{cm.edges[i + 1]:<7.0f} {cm.labels[i]:<9} "
            f"{cm.entries[i]:6d}  {cm.hazard[i]:.3f}"
        )
    return {
        "run": run.name,
        "track": track.name,
        "greedy_episodes": n,
        "seed": seed,
        "traversal_probability": p,
        "features": feats,
        "crash_sides": sides,
    }


def _report(
    run: Path, last: int, bin_m: float, top: int, episodes: tuple[int, int] | None = None
) -> dict:
    _, track = _run_config(run)
    rows = read_rows(run / "metrics.csv")
    if not rows:
        raise ValueError(f"{run / 'metrics.csv'} has no episodes yet")
    if episodes is not None:
        lo, hi = episodes
        rows = [r for r in rows if lo <= int(float(r["episode"])) <= hi]
        if not rows:
            raise ValueError(f"{run / 'metrics.csv'} has no episodes in {lo}..{hi}")
    else:
        rows = rows[-last:] if last > 0 else rows
    cm = crash_map(rows, track, bin_m)
    goal = track.goal_s or track.length
    p = cm.traversal_probability(goal)
    first_ep, last_ep = rows[0].get("episode", "?"), rows[-1].get("episode", "?")
    print(
        f"{run.name}: track {track.name!r} ({goal:.0f} m to the goal), training episodes "
        f"{first_ep}-{last_ep} ({cm.episodes}), bins of {bin_m:g} m"
    )
    print(
        f"  failures: {int(cm.crashes.sum())} collisions, {int(cm.stalls.sum())} stalls; "
        f"P(one episode from the fixed start reaches the goal) ~ {p:.3g}"
    )
    print("  feature   bins  failures  share  mean hazard  survival of all such bins")
    feats = cm.by_feature()
    for name, f in feats.items():
        print(
            f"  {name:<9} {f['bins']:>4}  {f['failures']:>8}  {f['failure_share']:>5.0%}  "
            f"{f['mean_hazard']:>11.3f}  {f['survival']:.3g}"
        )
    h = np.nan_to_num(cm.hazard, nan=-1.0)
    order = np.argsort(-h)[:top]
    print(f"  the {top} most dangerous bins: arc length (m), label, turn (deg), entries, hazard")
    for i in order:
        print(
            f"    {cm.edges[i]:7.0f}-{cm.edges[i + 1]:<7.0f} {cm.labels[i]:<9} "
            f"{cm.turn_deg[i]:5.0f}  {cm.entries[i]:6d}  {cm.hazard[i]:.3f}"
        )
    ev = read_rows(run / "eval.csv") if (run / "eval.csv").is_file() else []
    # the evaluations made during the same training episodes
    first = float(rows[0].get("episode") or 0)
    final = float(rows[-1].get("episode") or math.inf)
    ends = [
        float(r["distance"])
        for r in ev
        if r.get("completed") in ("0", "False") and first <= float(r["episode"]) <= final + 1
    ]
    greedy = {}
    if ends:
        labs = [cm.labels[min(int(x // bin_m), len(cm.labels) - 1)] for x in ends]
        greedy = {name: labs.count(name) for name, _ in FEATURES}
        print(
            f"  greedy fixed-start evaluations in these episodes that ended short of the goal: "
            f"{len(ends)}; "
            "where: " + ", ".join(f"{k} {v}" for k, v in greedy.items())
        )
        bins, counts = np.unique(
            [min(int(x // bin_m), len(cm.labels) - 1) for x in ends], return_counts=True
        )
        common = sorted(zip(counts, bins, strict=True), reverse=True)[:3]
        print(
            "  their most common end bins: "
            + ", ".join(
                f"{cm.edges[b]:.0f}-{cm.edges[b + 1]:.0f} m ({cm.labels[b]}) x{c}"
                for c, b in common
            )
        )
    return {
        "run": run.name,
        "track": track.name,
        "episodes": cm.episodes,
        "traversal_probability": p,
        "features": feats,
        "greedy_ends": greedy,
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path, help="run folders (runs/<name>)")
    p.add_argument(
        "--last-episodes",
        type=int,
        default=2000,
        help="use only the last N training episodes (0: all; default 2000)",
    )
    p.add_argument(
        "--episodes",
        type=int,
        nargs=2,
        metavar=("FIRST", "LAST"),
        default=None,
        help="use training episodes FIRST..LAST instead of the last N",
    )
    p.add_argument("--bin", type=float, default=25.0, help="bin length, m (default 25)")
    p.add_argument("--top", type=int, default=8, help="most dangerous bins to list")
    p.add_argument("--json", type=Path, default=None, help="also write the figures here")
    p.add_argument(
        "--greedy",
        type=int,
        default=0,
        metavar="N",
        help="map N greedy episodes of the run's best.pt from dynamic starts "
        "instead of the training episodes",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the --greedy starts")
    a = p.parse_args(argv)
    if a.last_episodes < 0 or not a.bin > 0 or a.top < 0 or a.greedy < 0:
        p.error("--last-episodes and --greedy must be >= 0, --bin > 0 and --top >= 0")
    if a.episodes is not None and not 1 <= a.episodes[0] <= a.episodes[1]:
        p.error("--episodes FIRST LAST needs 1 <= FIRST <= LAST")
    out = []
    for run in a.runs:
        try:
            if a.greedy:
                out.append(_report_greedy(run, a.greedy, a.seed, a.bin, a.top))
            else:
                out.append(_report(run, a.last_episodes, a.bin, a.top, a.episodes))
        except (FileNotFoundError, ValueError, TrackError) as exc:
            print(f"crash_map: error: {exc}", file=sys.stderr)
            return 2
    if a.json:
        a.json.write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
