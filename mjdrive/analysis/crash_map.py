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

This module is the command and its report; the numbers (the bins, their hazards and labels,
greedy episodes as rows, the walls hit) are :mod:`mjdrive.analysis.crash_bins`'.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from mjdrive.analysis.crash_bins import (
    FEATURES,
    crash_map,
    crash_sides,
    greedy_episodes,
)
from mjdrive.centerline import Track, TrackError, load_track
from mjdrive.run_folder import read_rows

# The numbers are mjdrive.analysis.crash_bins'; this module is the command and its reports.
__all__ = ["main"]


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
