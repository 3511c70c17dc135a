"""Does an exported policy decide like the trained one? ONNX Runtime policies, recorded env
states, and action / Q-value comparisons.

The states are recorded by driving the reference policy epsilon-greedily on the real env
(dynamic starts, so they cover the whole track and the odd near-crash), not drawn at random:
agreement on states the car never sees says little.
"""

from __future__ import annotations

import os
from collections.abc import Callable

import numpy as np

from mjdrive.evaluation import QPolicy, evaluate_policy, make_env

__all__ = ["FP32_RTOL", "OnnxPolicy", "record_states", "compare", "drive"]

#: fp32 ONNX Runtime vs torch: Q-values agree within ``FP32_RTOL * max(1, max |Q|)``.
FP32_RTOL = 1e-5


def _ort():
    try:
        import onnxruntime
    except ImportError as exc:
        raise ImportError(
            "ONNX export needs onnx and onnxruntime: pip install 'mjdrive[export]'"
        ) from exc
    return onnxruntime


class OnnxPolicy(QPolicy):
    """Greedy policy of an exported ``.onnx`` Q-network, run by ONNX Runtime on the CPU (a
    :class:`~mjdrive.evaluation.QPolicy`).

    Args:
        path: the ``.onnx`` file (input ``obs`` ``(batch, obs_dim)`` float32, output Q-values).
        threads: intra-op threads (1: one core, as on a small embedded CPU).
    """

    def __init__(self, path: str | os.PathLike, threads: int = 1) -> None:
        ort = _ort()
        if not os.path.isfile(path):
            raise ValueError(
                f"ONNX model {path} does not exist; write one with "
                "`mjdrive-export CHECKPOINT --onnx OUT.onnx`"
            )
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ValueError(
                f"ONNX model {path} cannot be loaded ({type(exc).__name__}: "
                f"{exc}); re-export it with mjdrive-export"
            ) from exc
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        self.obs_dim = int(inp.shape[1])
        self.path = str(path)

    def q_batch(self, obs: np.ndarray) -> np.ndarray:
        """Q-values ``(n, n_actions)`` of ``(n, obs_dim)`` observations, in one run."""
        x = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        return self.session.run(None, {self.input_name: x})[0]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of one observation, float64."""
        return self.q_batch(obs)[0].astype(np.float64)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return self.q_batch(obs).argmax(axis=1)

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.q_batch(obs)[0].argmax())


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
