"""A policy on a set of procedural tracks: one greedy drive from each track's fixed start.

The test cell of the procedural-track study (issue #37 item 3): train on the first N tracks
of the ``"train"`` split, then drive each of ``num_tracks`` tracks of the ``"test"`` split
(never trained on) from its fixed start, under the procgen tasks' default time limit (start
to goal at 2 m/s). The same on the ``"train"`` split gives the other side of the
generalisation gap.

    python -m mjdrive.analysis.track_set_eval runs/<run>/best.pt --split test --num-tracks 20
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any

import numpy as np

from mjdrive import procedural
from mjdrive.analysis.generalization import evaluate_cell, range_heuristic_policy
from mjdrive.procedural_set import TrackSet
from mjdrive.suite.procgen import time_limit
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = ["evaluate_track_set", "summarize_track_set"]


def evaluate_track_set(
    policy_fn: Callable[[np.ndarray], int],
    tracks: TrackSet,
    max_episode_seconds: float | None = None,
    progress: Callable[[dict], None] | None = None,
) -> list[dict]:
    """One greedy drive of ``policy_fn`` from the fixed start of every track of ``tracks``.

    Args:
        policy_fn: ``policy_fn(obs: float32[10]) -> int``, greedy (``reset()`` is called
            before each drive if it has one).
        tracks: The set (split, number, length, width, difficulty).
        max_episode_seconds: Sim-time cap of each drive (s); ``None``: the procgen tasks'
            default, start to goal at 2 m/s.
        progress: Called with each row as it is finished.

    Returns:
        One row per track: :func:`mjdrive.analysis.generalization.evaluate_cell`'s keys
        (``completed``, ``mean_distance``, ``mean_distance_fraction``,
        ``mean_completion_time_min`` ...) with ``cell`` ``procgen_<split>``, ``track_index``
        and ``track_seed``.
    """
    rows = []
    for i in range(len(tracks)):
        track = tracks.track(i)
        limit = time_limit(track) if max_episode_seconds is None else float(max_episode_seconds)
        row = evaluate_cell(policy_fn, track, "fixed_start", 1, None, limit)
        row.update(cell=f"procgen_{tracks.split}", track_index=i, track_seed=tracks.seed(i))
        rows.append(row)
        if progress is not None:
            progress(row)
    return rows


def summarize_track_set(rows: list[dict]) -> dict[str, Any]:
    """The set's completion rate, mean distance fraction and median lap (completed drives)."""
    laps = [r["mean_completion_time_min"] for r in rows if r["completed"]]
    return {
        "tracks": len(rows),
        "completed": sum(r["completed"] for r in rows),
        "completion_rate": float(np.mean([r["completed"] for r in rows])) if rows else math.nan,
        "mean_distance_fraction": float(np.mean([r["mean_distance_fraction"] for r in rows]))
        if rows
        else math.nan,
        "median_lap_min": float(np.median(laps)) if laps else math.nan,
    }


def main(argv: list[str] | None = None) -> None:
    """Completion of a checkpoint (or the scripted ``heuristic``) on a set of tracks."""
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("policy", help="checkpoint.pt / best.pt / run folder, or 'heuristic'")
    p.add_argument("--split", default="test", choices=["train", "test"])
    p.add_argument("--num-tracks", type=int, default=20)
    p.add_argument("--difficulty", default=str(procedural.DEFAULT_DIFFICULTY))
    p.add_argument("--track-length", type=float, default=procedural.DEFAULT_LENGTH)
    p.add_argument("--track-width", type=float, default=DEFAULT_WIDTH)
    p.add_argument("--max-episode-seconds", type=float, default=None)
    args = p.parse_args(argv)
    difficulty: Any = args.difficulty
    if difficulty not in procedural.DIFFICULTIES:
        difficulty = float(difficulty)
    tracks = TrackSet(args.split, args.num_tracks, args.track_length, args.track_width, difficulty)
    if args.policy == "heuristic":
        policy: Any = range_heuristic_policy
    else:
        from mjdrive.evaluation import load_policy

        policy = load_policy(args.policy)
    rows = evaluate_track_set(
        policy,
        tracks,
        args.max_episode_seconds,
        progress=lambda r: print(
            f"track {r['track_index']} (seed {r['track_seed']}): "
            f"{'completed' if r['completed'] else 'not completed'}, "
            f"{r['mean_distance']:.0f} m",
            flush=True,
        ),
    )
    s = summarize_track_set(rows)
    print(
        f"{args.split}: {s['completed']}/{s['tracks']} completed, mean distance fraction "
        f"{s['mean_distance_fraction']:.3f}, median lap {s['median_lap_min']:.2f} sim min"
    )


if __name__ == "__main__":
    main()
