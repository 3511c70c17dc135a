"""Procedural tracks at scale: every generated track valid, the scripted driver laps a sample.

    PYTHONPATH=. python benchmarks/procgen_validity.py --tracks 200 --drive 20 \
        --difficulty easy hard --json procgen_validity.json

For each difficulty, tracks ``0 .. tracks - 1`` of the split (``mjdrive.procedural_set``):
each is generated (``generate_track`` checks it, ``Track.check_drivable``: no turn tighter
than half the corridor, no two stretches of corridor closer than it and two walls), then
checked again for what the generator promises (length at least the one asked for, the goal
one full lap, the start on a straight) and measured (``mjdrive.track_stats``). On ``drive``
of them, evenly spaced, the scripted pure-pursuit driver (``mjdrive.controllers.drive``)
drives from the fixed start under the procgen tasks' default time limit (start to goal at
2 m/s); it must reach the goal without touching a wall. Exit status 1 if any track fails.
``tests/test_procgen_scale.py`` (slow) runs it at 200 / 20.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

if __package__ in (None, ""):  # `python benchmarks/procgen_validity.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402

from mjdrive import procedural  # noqa: E402
from mjdrive.controllers import drive  # noqa: E402
from mjdrive.procedural_set import TrackSet  # noqa: E402
from mjdrive.suite.procgen import time_limit  # noqa: E402
from mjdrive.track_stats import track_stats  # noqa: E402


def check_track(tracks: TrackSet, index: int) -> dict:
    """Generates track ``index`` and checks it; ``problem`` is ``None`` when it is valid."""
    start = time.perf_counter()
    try:
        track = tracks.track(index)
        track.check_drivable()
    except ValueError as exc:  # TrackError included
        return {"index": index, "seed": tracks.seed(index), "problem": str(exc)}
    seconds = time.perf_counter() - start
    settings = procedural.settings(tracks.difficulty, tracks.width)
    problem = None
    if not tracks.length <= track.length <= tracks.length + 4 * settings.pitch:
        problem = f"loop of {track.length:.1f} m for {tracks.length:.1f} m asked"
    elif track.goal_s != track.length:
        problem = f"goal at {track.goal_s:.1f} m of a {track.length:.1f} m loop"
    elif np.ptp(track.heading_at(np.linspace(0.0, settings.pitch - 0.1, 8))) > 1e-9:
        problem = "the fixed start is not on a straight"
    stats = track_stats(track)
    return {"index": index, "seed": tracks.seed(index), "problem": problem,
            "generate_s": seconds, **stats}  # fmt: skip


def drive_track(tracks: TrackSet, index: int) -> dict:
    """The scripted driver's lap of track ``index`` from its fixed start."""
    track = tracks.track(index)
    result = drive(track, time_limit=time_limit(track))
    return {
        "index": index,
        "seed": tracks.seed(index),
        "goal": result["goal"],
        "collision": result["collision"],
        "distance": result["distance"],
        "lap_minutes": result["lap_minutes"],
        "wall_seconds": result["wall_seconds"],
    }


def check(difficulty, tracks: int, drives: int, length: float, split: str = "train") -> dict:
    """Every check of one difficulty: ``tracks`` generated, ``drives`` of them driven."""
    track_set = TrackSet(split, tracks, length=length, difficulty=difficulty)
    checked = [check_track(track_set, i) for i in range(tracks)]
    sample = sorted({int(i) for i in np.linspace(0, tracks - 1, min(drives, tracks))})
    driven = [drive_track(track_set, i) for i in sample] if drives else []
    valid = [c for c in checked if c["problem"] is None]
    summary = {
        "difficulty": track_set.difficulty,
        "length": length,
        "split": split,
        "tracks": tracks,
        "valid": len(valid),
        "problems": [c for c in checked if c["problem"] is not None],
        "driven": len(driven),
        "reached_goal": sum(d["goal"] and not d["collision"] for d in driven),
        "drives": driven,
    }
    for key in ("generate_s", "length", "min_radius", "hairpins_per_km", "corners_per_km",
                "chicane_bends_per_km"):  # fmt: skip
        values = [c[key] for c in valid]
        summary[f"{key}_median"] = float(np.median(values)) if values else None
        summary[f"{key}_range"] = [float(min(values)), float(max(values))] if values else None
    if driven:
        laps = [d["lap_minutes"] for d in driven if d["goal"]]
        summary["lap_minutes_median"] = float(np.median(laps)) if laps else None
    return summary


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--tracks", type=int, default=200, help="tracks per difficulty")
    p.add_argument("--drive", type=int, default=20, help="of them, driven by the scripted driver")
    p.add_argument("--difficulty", nargs="+", default=["easy", "hard"])
    p.add_argument("--length", type=float, default=procedural.DEFAULT_LENGTH)
    p.add_argument("--split", default="train", choices=["train", "test"])
    p.add_argument("--json", metavar="PATH", help="write every figure to PATH")
    args = p.parse_args(argv)
    start = time.perf_counter()
    results = []
    for difficulty in args.difficulty:
        try:
            difficulty = float(difficulty)
        except ValueError:
            pass
        r = check(difficulty, args.tracks, args.drive, args.length, args.split)
        results.append(r)
        print(
            f"difficulty {r['difficulty']:g}: {r['valid']}/{r['tracks']} valid "
            f"(loop {r['length_median']:.0f} m, r_min {r['min_radius_median']:.2f} m, "
            f"{r['hairpins_per_km_median']:.1f} hairpins/km, "
            f"{r['chicane_bends_per_km_median']:.1f} chicane S-bends/km, "
            f"{r['generate_s_median']:.2f} s to generate); scripted driver: "
            f"{r['reached_goal']}/{r['driven']} reached the goal"
            + (
                f", median lap {r['lap_minutes_median']:.2f} sim min"
                if r.get("lap_minutes_median")
                else ""
            )  # fmt: skip
        )
        for bad in r["problems"]:
            print(f"  track {bad['index']} (seed {bad['seed']}): {bad['problem']}")
        for d in r["drives"]:
            if not d["goal"] or d["collision"]:
                print(f"  drive of track {d['index']} (seed {d['seed']}) failed: {d}")
    wall = time.perf_counter() - start
    print(f"{wall:.0f} s wall")
    if args.json:
        from benchmarks.env_speed import machine

        with open(args.json, "w", encoding="utf-8") as f:
            json.dump({"results": results, "wall_seconds": wall, "machine": machine(),
                       "argv": sys.argv}, f, indent=1)  # fmt: skip
    ok = all(r["valid"] == r["tracks"] and r["reached_goal"] == r["driven"] for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
