"""The benchmark's score: one fixed protocol that any policy can be run on, and one number.

An env becomes a benchmark when anyone can evaluate any agent the same way and get the same
number. :func:`score` drives a policy greedily on a fixed protocol per track and env version:

* ``episodes`` **jittered fixed starts** — the fixed start with the dynamic start's own jitter
  (lateral ±0.5 m, heading ±0.15 rad, uniform), the paper's evaluation made robust to the
  exact start pose; their completed drives are laps, and give the lap time;
* ``episodes`` **unseen starts** — start points drawn uniformly along the track (and the same
  jitter), each episode a new one, driving to the goal.

Both streams are seeded from ``seed`` plus fixed offsets (:data:`mjdrive.seeds.SCORE_JITTERED`,
:data:`mjdrive.seeds.SCORE_UNSEEN`) that no training or evaluation run uses; every episode
has the time limit of the env id. The **score** is the mean over all ``2 * episodes`` drives
of ``completed * bound / time``: ``time`` is the drive's sim time and ``bound`` the fastest
drive from rest over the same arc at the drive controller's limits
(:func:`mjdrive.speed_bound.drive_bound_seconds`). A car at that bound that never fails scores
1.0; a drive that does not reach the goal scores 0. Completion rates, the lap time (median and
IQR of the completed fixed-start drives) and the distance of the drives that failed come with
it. The same policy gives the same score on any machine with the same mujoco build (the
physics is deterministic; ``tests/test_benchmark.py``).

    mjdrive-score --pretrained paper-dynamic --track paper
    mjdrive-score runs/paper-dynamic-s0/best.pt --track paper --json score.json
    mjdrive-score policy.onnx --track technical
    mjdrive-score sb3_ppo.zip --track paper          # an SB3 model (pip install 'mjdrive[bench]')
    mjdrive-score --callable mypkg.agents:drive --track paper
    mjdrive-score --scripted --track paper            # the scripted pure-pursuit driver
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import re
import sys
from collections.abc import Callable
from typing import Any

import gymnasium
import mujoco
import numpy as np

from mjdrive import seeds
from mjdrive._version import __version__
from mjdrive.centerline import load_track
from mjdrive.evaluation import ScriptedPolicy, evaluate_policy, load_policy
from mjdrive.speed_bound import drive_bound_seconds

__all__ = ["SCORING_PROTOCOL", "score", "env_ids", "latest_version", "markdown_row", "main"]

#: The start jitter of both streams (the dynamic start's own, ``train_jittered_fixed``'s).
JITTER = {"lateral_jitter": 0.5, "yaw_jitter": 0.15}
#: The two streams of drives: their task kwargs and the offset of their env seed.
STREAMS: dict[str, dict[str, Any]] = {
    "jittered_fixed": {"task_kwargs": dict(JITTER), "seed_offset": seeds.SCORE_JITTERED},
    "unseen_starts": {
        "task_kwargs": {**JITTER, "start_period": 1},
        "seed_offset": seeds.SCORE_UNSEEN,
    },
}
#: What a score's JSON records as its protocol (with the episodes, seed and env ids).
SCORING_PROTOCOL: dict[str, Any] = {
    "name": "mjdrive-score",
    "protocol_version": 1,
    "streams": STREAMS,
    "score": "mean over drives of completed * bound_s / sim_time_s; bound_s: "
    "mjdrive.speed_bound.drive_bound_seconds over the drive's start-to-goal arc",
}


def latest_version() -> int:
    """The newest registered version of the mjdrive ids (``import mjdrive`` registers them)."""
    found = [
        int(m.group(1))
        for name in gymnasium.registry
        if (m := re.fullmatch(r"mjdrive/TrackFixedStart-v(\d+)", name))
    ]
    if not found:
        raise RuntimeError("no mjdrive ids are registered: import mjdrive first")
    return max(found)


def env_ids(version: int, continuous: bool = False) -> dict[str, str]:
    """The Gymnasium ids of the two streams, for one env version."""
    if continuous:
        ids = {
            "jittered_fixed": f"mjdrive/TrackContinuous-v{version}",
            "unseen_starts": f"mjdrive/TrackContinuousDynamicStart-v{version}",
        }
    else:
        ids = {
            "jittered_fixed": f"mjdrive/TrackFixedStart-v{version}",
            "unseen_starts": f"mjdrive/TrackDynamicStart-v{version}",
        }
    missing = [i for i in ids.values() if i not in gymnasium.registry]
    if missing:
        raise ValueError(
            f"env version {version} is not registered ({', '.join(missing)}); "
            f"the registered versions go up to v{latest_version()}"
        )
    return ids


def score(
    policy: Callable[[np.ndarray], Any] | str,
    track: str = "paper",
    *,
    episodes: int = 20,
    seed: int = 0,
    version: int | None = None,
    continuous: bool = False,
    label: str | None = None,
) -> dict:
    """Score ``policy`` on ``track`` (see the module docstring for the protocol).

    Args:
        policy: ``obs -> action`` (a :class:`mjdrive.policy.Policy`; ``reset()`` is called
            before each episode if it has one), or ``"scripted"`` for the scripted driver.
        track: a shipped track name or a centerline CSV.
        episodes: drives per stream (jittered fixed starts, unseen starts).
        seed: the scoring seed stream (publish with 0, the default).
        version: env id version (default: the newest registered).
        continuous: score on the continuous-action ids (``(speed, steer)`` actions).
        label: the policy's name in the report.

    Returns:
        A JSON-ready dict: ``score``, ``completion_rate`` (and per stream),
        ``lap_min_median`` / ``lap_min_iqr`` (completed fixed-start drives; NaN if none),
        ``failed_distance_median`` (m), ``bound_lap_min``, ``env_ids``, ``versions``,
        ``scoring_protocol``, ``episodes``, ``seed`` and one row per drive in ``drives``.
    """
    if isinstance(episodes, bool) or not isinstance(episodes, int | np.integer) or episodes < 1:
        raise ValueError(f"episodes must be an int >= 1 (drives per stream), got {episodes!r}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ValueError(f"seed must be an int >= 0, got {seed!r}")
    if not (policy == "scripted" or callable(policy)):
        raise ValueError(f"policy must be callable (obs -> action) or 'scripted', got {policy!r}")
    track_obj = load_track(track)
    version = latest_version() if version is None else int(version)
    ids = env_ids(version, continuous)
    drives = []
    bounds: dict[float, float] = {0.0: drive_bound_seconds(track_obj, 0.0)}
    for stream, spec in STREAMS.items():
        env = gymnasium.make(
            ids[stream],
            track=track,
            task_kwargs={**spec["task_kwargs"], "random": int(seed) + spec["seed_offset"]},
            disable_env_checker=True,
        )
        try:
            fn: Any = ScriptedPolicy(env.unwrapped, track) if policy == "scripted" else policy
            results = evaluate_policy(fn, env=env, episodes=int(episodes), trajectory=False)
        finally:
            env.close()
        for r in results:
            start = float(r["start_arc_length"])
            if start not in bounds:  # every fixed-start drive shares one bound
                bounds[start] = drive_bound_seconds(track_obj, start)
            bound = bounds[start]
            eff = bound / r["sim_time"] if r["completed"] else 0.0
            drives.append({"stream": stream, **_plain(r), "bound_s": bound, "score": eff})
    return _summary(drives, track_obj, bounds[0.0], ids, version, int(episodes), int(seed), label)


def _plain(result: dict) -> dict:
    keys = ("start_arc_length", "distance", "completed", "completion_time_min", "sim_time",
            "steps", "collision", "stalled", "return")  # fmt: skip
    return {
        k: (v.item() if isinstance(v, np.generic) else v)
        for k in keys
        if (v := result.get(k)) is not None
    }


def _summary(drives, track, lap_bound_s, ids, version, episodes, seed, label) -> dict:
    done = np.array([d["completed"] for d in drives], dtype=bool)
    laps = np.array(
        [d["sim_time"] / 60 for d in drives if d["stream"] == "jittered_fixed" and d["completed"]]
    )
    failed = np.array([d["distance"] for d in drives if not d["completed"]])
    rate = {
        s: float(np.mean([d["completed"] for d in drives if d["stream"] == s])) for s in STREAMS
    }
    return {
        "label": label,
        "track": track.name,
        "score": float(np.mean([d["score"] for d in drives])),
        "completion_rate": float(done.mean()),
        "completion_rate_jittered_fixed": rate["jittered_fixed"],
        "completion_rate_unseen_starts": rate["unseen_starts"],
        "lap_min_median": float(np.median(laps)) if laps.size else math.nan,
        "lap_min_iqr": [float(q) for q in np.percentile(laps, [25, 75])] if laps.size else None,
        "failed_distance_median": float(np.median(failed)) if failed.size else math.nan,
        "bound_lap_min": lap_bound_s / 60,
        "episodes": episodes,
        "seed": seed,
        "env_ids": ids,
        "versions": {"env": version, "mjdrive": __version__, "mujoco": mujoco.__version__},
        "scoring_protocol": SCORING_PROTOCOL,
        "drives": drives,
    }


def markdown_row(result: dict) -> str:
    """``| policy | track | env | score | completed (fixed / unseen) | lap median (IQR) |``."""
    iqr = result["lap_min_iqr"]
    lap = f"{result['lap_min_median']:.2f} ({iqr[0]:.2f}-{iqr[1]:.2f})" if iqr else "-"
    return (
        f"| {result['label']} | {result['track']} | v{result['versions']['env']} | "
        f"{result['score']:.3f} | {result['completion_rate_jittered_fixed']:.0%} / "
        f"{result['completion_rate_unseen_starts']:.0%} | {lap} |"
    )


def _load_callable(spec: str) -> Callable:
    module, sep, attr = spec.partition(":")
    if not sep or not module or not attr:
        raise ValueError(f"--callable {spec!r}: write it as package.module:function")
    try:
        fn = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"--callable {spec!r} cannot be imported: {exc}") from exc
    return fn() if isinstance(fn, type) else fn  # a class: one instance of it


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjdrive-score", description=__doc__.splitlines()[0],
        epilog="The protocol and the score's definition: docs/BENCHMARK.md.",
    )  # fmt: skip
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("policy", nargs="?", help="a .pt checkpoint or run folder, .onnx, SB3 .zip")
    src.add_argument("--pretrained", metavar="NAME", help="a shipped policy (mjdrive.pretrained)")
    src.add_argument("--callable", metavar="MODULE:ATTR", help="a Python obs -> action callable")
    src.add_argument("--scripted", action="store_true", help="the scripted pure-pursuit driver")
    p.add_argument("--track", default="paper", help="track name or centerline CSV")
    p.add_argument("--episodes", type=int, default=20, help="drives per stream (default 20)")
    p.add_argument("--seed", type=int, default=0, help="scoring seed stream (publish with 0)")
    p.add_argument("--env-version", type=int, help="env id version (default: the newest)")
    p.add_argument("--continuous", action="store_true", help="the continuous-action ids")
    p.add_argument("--label", help="the policy's name in the report")
    p.add_argument("--json", help="where to write the JSON (default score-LABEL-TRACK.json)")
    p.add_argument("--device", default="cpu", help="torch device of a checkpoint or SB3 model")
    return p


def main(argv: list[str] | None = None) -> int:
    a = _parser().parse_args(argv)
    policy: Any
    try:
        if a.scripted:
            policy, label = "scripted", "scripted"
        elif a.pretrained:
            policy, label = load_policy(f"pretrained:{a.pretrained}"), a.pretrained
        elif a.callable:
            policy, label = _load_callable(a.callable), a.callable
        else:
            policy, label = load_policy(a.policy, a.device), a.policy
        continuous = a.continuous or getattr(policy, "discrete", True) is False
        result = score(
            policy, a.track, episodes=a.episodes, seed=a.seed, version=a.env_version,
            continuous=continuous, label=a.label or label,
        )  # fmt: skip
    except (ValueError, OSError) as exc:
        print(f"mjdrive-score: error: {exc}", file=sys.stderr)
        return 2
    safe = re.sub(r"[^A-Za-z0-9._-]+", "_", str(result["label"])).strip("_")
    path = a.json or f"score-{safe}-{result['track']}.json"
    with open(path, "w") as f:
        json.dump(result, f, indent=1)
    print(
        f"{result['label']} on {result['track']} ({result['env_ids']['jittered_fixed']}, "
        f"{a.episodes} + {a.episodes} drives, seed {a.seed}): score {result['score']:.3f}; "
        f"completed {result['completion_rate_jittered_fixed']:.0%} of the jittered fixed "
        f"starts, {result['completion_rate_unseen_starts']:.0%} of the unseen starts; "
        f"lap median {result['lap_min_median']:.2f} min (bound {result['bound_lap_min']:.2f})"
    )
    print(markdown_row(result))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
