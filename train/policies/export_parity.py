"""Does an exported policy decide like the trained one? ONNX Runtime policies, recorded env
states, and action / Q-value comparisons.

The states are recorded by driving the reference policy epsilon-greedily on the real env
(dynamic starts, so they cover the whole track and the odd near-crash), not drawn at random:
agreement on states the car never sees says little.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from mjdrive.evaluation import evaluate_policy, make_env

__all__ = ["FP32_RTOL", "record_states", "compare", "drive"]

#: fp32 ONNX Runtime vs torch: Q-values agree within ``FP32_RTOL * max(1, max |Q|)``.
FP32_RTOL = 1e-5


def record_states(
    policy: Callable[[np.ndarray], int],
    n: int,
    track: str = "paper",
    start: str = "dynamic",
    *,
    epsilon: float = 0.1,
    seed: int = 0,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
) -> np.ndarray:
    """Observations met while driving ``policy`` epsilon-greedily, episode after episode.

    Args:
        policy: ``obs -> action`` (the reference policy).
        n: number of states to record.
        track: track name or CSV.
        start: ``"dynamic"`` (default: starts all over the track) or ``"fixed"``.
        epsilon: probability of a uniformly random action at each step.
        seed: seeds the env's starts and the random actions.
        task_kwargs: task kwargs (e.g. the run's).
        environment_kwargs: environment kwargs.

    Returns:
        ``(n, obs_dim)`` float32 states.
    """
    if n <= 0 or not 0.0 <= epsilon <= 1.0:
        raise ValueError(f"need n > 0 and 0 <= epsilon <= 1, got n={n}, epsilon={epsilon}")
    rng = np.random.default_rng(seed)
    env = make_env(track, start, task_kwargs, environment_kwargs, seed)
    states: list[np.ndarray] = []
    try:
        while len(states) < n:
            obs, _ = env.reset()
            done = False
            while not done and len(states) < n:
                states.append(np.asarray(obs, dtype=np.float32))
                a = (
                    int(rng.integers(env.action_space.n))
                    if rng.random() < epsilon
                    else int(policy(obs))
                )
                obs, _, terminated, truncated, _ = env.step(a)
                done = terminated or truncated
    finally:
        env.close()
    return np.stack(states)


def compare(
    q_ref: np.ndarray,
    candidate: Callable[[np.ndarray], np.ndarray],
    states: np.ndarray,
    rtol: float = FP32_RTOL,
) -> dict:
    """Greedy actions and Q-values of ``candidate`` against reference Q-values.

    ``candidate`` runs one state at a time (batch 1, as on the car: a dynamically quantised
    model scales its activations per batch, so batching would change its answers).

    Args:
        q_ref: ``(n, n_actions)`` reference Q-values of ``states``.
        candidate: ``obs (1, obs_dim) -> Q (1, n_actions)``.
        states: ``(n, obs_dim)`` recorded states.
        rtol: tolerance relative to ``max(1, max |q_ref|)``.

    Returns:
        ``n``, ``action_agreement`` (fraction in [0, 1]), ``disagreements``,
        ``near_ties`` (disagreements where the reference's two best actions lie within the
        tolerance), ``max_abs_q_diff``, ``median_abs_q_diff`` (median over states of the
        largest difference), ``median_top2_gap`` (median over states of the reference's
        gap between its two best actions), ``q_scale`` (max |q_ref|), ``tolerance`` and
        ``q_within_tolerance``.
    """
    q_c = np.concatenate([candidate(s[None]) for s in states]).astype(np.float64)
    q_ref = np.asarray(q_ref, dtype=np.float64)
    a_ref, a_c = q_ref.argmax(axis=1), q_c.argmax(axis=1)
    scale = float(np.abs(q_ref).max())
    tol = rtol * max(1.0, scale)
    diff = a_ref != a_c
    top2 = np.sort(q_ref, axis=1)[:, -2:]
    ties = int(np.sum(diff & (top2[:, 1] - top2[:, 0] <= tol)))
    abs_diff = np.abs(q_c - q_ref)
    max_diff = float(abs_diff.max())
    return {
        "n": int(len(states)),
        "action_agreement": float(1.0 - diff.mean()),
        "disagreements": int(diff.sum()),
        "near_ties": ties,
        "max_abs_q_diff": max_diff,
        "median_abs_q_diff": float(np.median(abs_diff.max(1))),
        "median_top2_gap": float(np.median(top2[:, 1] - top2[:, 0])),
        "q_scale": scale,
        "tolerance": tol,
        "q_within_tolerance": bool(max_diff <= tol),
    }


def drive(
    policy: Callable[[np.ndarray], int],
    track: str = "paper",
    *,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
) -> dict:
    """One greedy episode from the fixed start: ``distance``, ``completed``,
    ``completion_time_min`` (None unless completed), ``steps``."""
    r = evaluate_policy(
        policy,
        track,
        "fixed",
        1,
        task_kwargs=task_kwargs,
        environment_kwargs=environment_kwargs,
        seed=0,
        trajectory=False,
    )[0]
    t = r["completion_time_min"]
    return {
        "distance": r["distance"],
        "completed": r["completed"],
        "completion_time_min": None if t != t else t,
        "steps": r["steps"],
    }
