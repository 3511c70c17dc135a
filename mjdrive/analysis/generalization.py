"""Does a driving policy generalise? Greedy evaluation in held-out cells.

The paper's claim is that dynamic-start training learns a *general* state-to-action mapping.
:func:`evaluate_generalization` tests that claim beyond the training track's fixed start:

- ``train_fixed``: the training track's fixed start (the paper's evaluation);
- ``train_unseen_starts``: ``n_starts`` start points drawn along the training track with a
  seed that no training or evaluation run uses;
- ``held_out:<name>``: a track never trained on (``paper_mirror``, ``spiral``,
  ``technical``), from its fixed start;
- ``train_randomized``: the training track's fixed start under domain randomisation (range
  noise, tyre friction, motor strength, start jitter);
- ``train_jittered_fixed``: the training track's fixed start with a uniform lateral offset
  and heading offset (:data:`DEFAULT_JITTER`: +/- 0.5 m, +/- 0.15 rad), nothing else changed.

Each row reports the completion rate (goal reached without a collision), the mean distance
(furthest forward progress, m), the distance as a fraction of the track's start-to-goal arc
(``track.goal_s``) and of the episode's own start-to-goal arc, and the mean completion time
(sim minutes) of the completed episodes. The policy is ``policy_fn(obs) -> int`` on the
10-float state; if it has a ``reset()`` method it is called before every episode.

Example (a trained DQN)::

    python -m mjdrive.analysis.generalization runs/paper-dynamic-s0/best.pt
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from mjdrive import seeds, suite
from mjdrive.centerline import load_track

#: Domain randomisation of the ``train_randomized`` cell (task kwargs of the track domain).
DEFAULT_RANDOMIZATION = {
    "range_noise": 0.05,
    "friction_range": (0.8, 1.2),
    "motor_gain_range": (0.85, 1.15),
    "lateral_jitter": 0.5,
    "yaw_jitter": 0.1,
}
#: Start jitter of the ``train_jittered_fixed`` cell (the dynamic start's own jitter).
DEFAULT_JITTER = {"lateral_jitter": 0.5, "yaw_jitter": 0.15}
#: Default held-out tracks.
DEFAULT_HELD_OUT = ("paper_mirror", "spiral", "technical")

ROW_KEYS = (
    "cell",
    "track",
    "task",
    "episodes",
    "completed",
    "completion_rate",
    "mean_distance",
    "mean_distance_fraction",
    "mean_progress_fraction",
    "mean_completion_time_min",
    "collisions",
    "distances",
)


def evaluate_generalization(
    policy_fn: Callable[[np.ndarray], int],
    train_track: str = "paper",
    held_out: Sequence[str] = DEFAULT_HELD_OUT,
    n_starts: int = 20,
    seed: int = 0,
    randomization: dict | None = None,
    n_randomized: int = 5,
    max_episode_seconds: float | None = None,
    progress: Callable[[dict], None] | None = None,
    n_jittered: int = 0,
) -> list[dict]:
    """Greedy evaluation of ``policy_fn`` in the generalisation cells (module docstring).

    Args:
        policy_fn: ``policy_fn(obs: float32[10]) -> int`` action in 0..6, greedy.
        train_track: The track the policy was trained on (shipped name, CSV path or Track).
        held_out: Tracks to evaluate from their fixed start (may be empty).
        n_starts: Episodes of the unseen-start cell (one new start each; 0 skips the cell).
        seed: Base seed; the cells use ``seed`` plus the offsets above.
        randomization: Task kwargs of the randomised cell; ``None`` uses
            :data:`DEFAULT_RANDOMIZATION`; ``{}`` skips the cell.
        n_randomized: Episodes of the randomised cell (0 skips it).
        max_episode_seconds: Cap on each episode's simulated time (s); ``None`` keeps the
            task default (start-to-goal at 4 m/s, at least 60 s).
        progress: Called with each row as it is finished (e.g. ``print``).
        n_jittered: Episodes of the jittered-fixed-start cell (0, the default, skips it).

    Returns:
        One dict per cell with the keys of :data:`ROW_KEYS`; ``mean_completion_time_min`` is
        NaN when no episode completed.
    """
    _check_arguments(policy_fn, n_starts, n_randomized, n_jittered, max_episode_seconds)
    cells = _cells(train_track, held_out, n_starts, seed, randomization, n_randomized, n_jittered)
    rows = []
    for cell, track, task, episodes, kwargs in cells:
        row = evaluate_cell(policy_fn, track, task, episodes, kwargs, max_episode_seconds)
        row["cell"] = cell
        rows.append({k: row[k] for k in ROW_KEYS})
        if progress is not None:
            progress(rows[-1])
    return rows


def _check_arguments(
    policy_fn: object,
    n_starts: int,
    n_randomized: int,
    n_jittered: int,
    max_episode_seconds: float | None,
) -> None:
    """Raises what :func:`evaluate_generalization` raises on a bad argument."""
    if not callable(policy_fn):
        raise TypeError("policy_fn must be callable: obs (float32[10]) -> action int")
    for name, value in (
        ("n_starts", n_starts),
        ("n_randomized", n_randomized),
        ("n_jittered", n_jittered),
    ):
        if int(value) != value or value < 0:
            raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
    if max_episode_seconds is not None and not (
        np.isfinite(max_episode_seconds) and max_episode_seconds > 0
    ):
        raise ValueError(f"max_episode_seconds must be > 0 or None, got {max_episode_seconds!r}")


#: One cell of :func:`evaluate_generalization`: ``(cell, track, task, episodes, task kwargs)``.
_Cell = tuple[str, object, str, int, dict[str, object]]


def _cells(
    train_track: str,
    held_out: Sequence[str],
    n_starts: int,
    seed: int,
    randomization: dict | None,
    n_randomized: int,
    n_jittered: int,
) -> list[_Cell]:
    """The cells of :func:`evaluate_generalization`, in their order (module docstring)."""
    if isinstance(held_out, str):
        held_out = (held_out,)
    randomization = dict(DEFAULT_RANDOMIZATION if randomization is None else randomization)

    cells: list[_Cell] = [("train_fixed", train_track, "fixed_start", 1, {"random": int(seed)})]
    if n_jittered:
        cells.append(
            (
                "train_jittered_fixed",
                train_track,
                "fixed_start",
                int(n_jittered),
                {"random": int(seed) + seeds.JITTERED_FIXED, **DEFAULT_JITTER},
            )
        )
    if n_starts:
        cells.append(
            (
                "train_unseen_starts",
                train_track,
                "dynamic_start",
                int(n_starts),
                {"random": int(seed) + seeds.UNSEEN_STARTS, "start_period": 1},
            )
        )
    for name in held_out:
        cells.append(
            (f"held_out:{_track_label(name)}", name, "fixed_start", 1, {"random": int(seed)})
        )
    if randomization and n_randomized:
        cells.append(
            (
                "train_randomized",
                train_track,
                "fixed_start",
                int(n_randomized),
                {"random": int(seed) + seeds.RANDOMIZED, **randomization},
            )
        )
    return cells


def evaluate_cell(
    policy_fn: Callable[[np.ndarray], int],
    track,
    task: str = "fixed_start",
    episodes: int = 1,
    task_kwargs: dict | None = None,
    max_episode_seconds: float | None = None,
) -> dict:
    """Runs ``episodes`` greedy episodes of one task and summarises them (one table row)."""
    track_obj = load_track(track)
    kwargs = {"track": track, **(task_kwargs or {})}
    if max_episode_seconds is not None:
        kwargs["time_limit"] = float(max_episode_seconds)
    env = suite.load("track", task, task_kwargs=kwargs)
    results = [_run_episode(env, policy_fn) for _ in range(int(episodes))]
    distances = np.array([r["distance"] for r in results], dtype=float)
    to_goal = np.array(
        [
            (track_obj.goal_s - r["start_arc_length"]) % track_obj.length or track_obj.length
            for r in results
        ]
    )
    done = [r for r in results if r["goal"] and not r["collision"]]
    n = len(results)
    return {
        "cell": task,
        "track": track_obj.name,
        "task": task,
        "episodes": n,
        "completed": len(done),
        "completion_rate": len(done) / n if n else math.nan,
        "mean_distance": float(distances.mean()) if n else math.nan,
        "mean_distance_fraction": float(distances.mean() / track_obj.goal_s) if n else math.nan,
        "mean_progress_fraction": float(np.mean(np.minimum(distances / to_goal, 1.0)))
        if n
        else math.nan,
        "mean_completion_time_min": float(np.mean([r["sim_time"] for r in done]) / 60.0)
        if done
        else math.nan,
        "collisions": int(sum(r["collision"] for r in results)),
        "distances": distances.tolist(),
    }


def _run_episode(env, policy_fn) -> dict:
    if hasattr(policy_fn, "reset"):
        policy_fn.reset()
    ts = env.reset()
    while not ts.last():
        ts = env.step(int(policy_fn(ts.observation["state"])))
    d = env.task.diagnostics
    return {
        "distance": float(d["distance"]),
        "start_arc_length": float(d["start_arc_length"]),
        "goal": bool(d["goal"]),
        "collision": bool(d["collision"]),
        "sim_time": float(d["sim_time"]),
    }


def _track_label(track) -> str:
    return getattr(track, "name", None) or str(track)


# ---------------------------------------------------------------------- baselines, output
def range_heuristic_policy(obs) -> int:
    """A physics-free scripted policy on the 10-float state, for tests and as a floor.

    Steers toward the side whose front-diagonal range is longer, brakes when the front range
    is short and pivots when it is very short. Ranges: 0 front, 1 front-left, 7 front-right.
    """
    front, front_left, front_right, v = float(obs[0]), float(obs[1]), float(obs[7]), float(obs[8])
    if front < 0.12:
        if v > 0.05:
            return 1  # brake
        return 4 if front_left >= front_right else 5  # pivot toward the open side
    if front < 0.3 and v > 0.2:
        return 1
    if front_left > front_right + 0.03:
        return 2
    if front_right > front_left + 0.03:
        return 3
    return 0


def format_table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    head = ("cell", "track", "episodes", "completion", "distance (m)", "fraction", "time (min)")
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for r in rows:
        t = r["mean_completion_time_min"]
        lines.append(
            f"| {r['cell']} | {r['track']} | {r['episodes']} | {r['completion_rate']:.2f} | "
            f"{r['mean_distance']:.1f} | {r['mean_distance_fraction']:.3f} | "
            f"{'-' if math.isnan(t) else f'{t:.2f}'} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    """Generalisation table of a trained checkpoint (or the scripted ``heuristic``)."""
    p = argparse.ArgumentParser(description=main.__doc__)
    p.add_argument("policy", help="checkpoint.pt / best.pt / run folder, or 'heuristic'")
    p.add_argument("--train-track", default="paper")
    p.add_argument("--held-out", nargs="*", default=list(DEFAULT_HELD_OUT))
    p.add_argument("--n-starts", type=int, default=20)
    p.add_argument("--n-randomized", type=int, default=5)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-episode-seconds", type=float, default=None)
    args = p.parse_args(argv)
    policy: Any
    if args.policy == "heuristic":
        policy = range_heuristic_policy
    else:
        from mjdrive.evaluation import load_policy

        policy = load_policy(args.policy)
    rows = evaluate_generalization(
        policy,
        args.train_track,
        tuple(args.held_out),
        n_starts=args.n_starts,
        seed=args.seed,
        n_randomized=args.n_randomized,
        max_episode_seconds=args.max_episode_seconds,
        progress=lambda r: print(
            f"{r['cell']}: completion {r['completion_rate']:.2f}, "
            f"distance {r['mean_distance']:.1f} m",
            flush=True,
        ),
    )
    print(format_table(rows))


if __name__ == "__main__":
    main()
