"""Policies and greedy evaluation, without torch: the boundary between the env and any agent.

A *policy* is anything that maps one observation to an action (:class:`Policy`); the
Q-network policies also take a batch and report Q-values (:class:`QPolicy`). Every policy
class of the project implements one of the two:

====================================================  ========  =============================
class                                                 protocol  forward pass
====================================================  ========  =============================
``mjdrive.train.policies.torch_policy.GreedyPolicy``  QPolicy   torch
:class:`mjdrive.pretrained.PretrainedPolicy`          QPolicy   numpy (:func:`mlp_q_values`)
:class:`mjdrive.onnx_policy.OnnxPolicy`               QPolicy   ONNX Runtime
``mjdrive.train.policies.sb3_policy.SB3Policy``       Policy    Stable-Baselines3 ``predict``
:class:`ScriptedPolicy`                               Policy    pure pursuit on the physics
:class:`mjdrive.analysis.trace.TracingPolicy`         Policy    wraps another policy
====================================================  ========  =============================

:func:`evaluate_policy` runs whole episodes of one policy and :func:`evaluate_batch` one
episode in every env of a vector env. On an mjdrive env each episode reports the paper's
evaluation metrics (section 5): distance along the centerline, whether the track was
traversed completely without a collision, the completion time in simulated minutes. On any
other Gymnasium env (whose ``info`` lacks ``distance``) it reports the return and the length.

:func:`load_policy` loads ``"pretrained:NAME"`` (numpy) itself, and a trainer's checkpoint
through the loader the trainer registers (entry point group ``mjdrive.policy_loaders``), so
that this module and ``mjdrive.analysis`` never import the trainer.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from importlib.metadata import entry_points
from typing import Any

import numpy as np

from mjdrive.policy import Action, Policy, QPolicy, mlp_q_values

__all__ = [
    "Action",
    "Policy",
    "QPolicy",
    "PRETRAINED_PREFIX",
    "POLICY_LOADERS",
    "ScriptedPolicy",
    "mlp_q_values",
    "make_env",
    "load_policy",
    "evaluate_policy",
    "evaluate_batch",
    "summarize",
]

#: ``load_policy("pretrained:paper-dynamic")`` loads a policy shipped in mjdrive.pretrained.
PRETRAINED_PREFIX = "pretrained:"
#: Entry point group of the checkpoint loaders (``mjdrive.train`` registers ``checkpoint``).
POLICY_LOADERS = "mjdrive.policy_loaders"
#: What the trajectory of an mjdrive episode records from ``info`` at every step.
TRAJECTORY_KEYS = ("x", "y", "arc_length")


class ScriptedPolicy(Policy):
    """:class:`mjdrive.controllers.PurePursuitController` as an ``obs -> action`` policy.

    It reads the car's pose from ``env.physics``, not from the observation.

    Args:
        env: the :class:`mjdrive.gym_env.TrackEnv` it drives.
        track: the track's name or CSV (the controller follows its centerline).
    """

    def __init__(self, env: Any, track: str) -> None:
        from mjdrive.controllers import PurePursuitController

        self.env = env
        self.controller = PurePursuitController(track)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.controller.act(self.env.physics))


def make_env(
    track: str,
    start: str = "fixed",
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    seed: int | None = None,
) -> Any:
    """Build one mjdrive environment for protocol ``start`` (``"fixed"`` / ``"dynamic"``).

    Args:
        track: track name or CSV path, or ``"procgen"``: procedural tracks, one drawn per
            episode from the set that ``task_kwargs``' ``num_tracks``, ``split``,
            ``difficulty``, ``track_length``, ``track_width`` choose
            (:class:`mjdrive.procgen_env.ProcgenTrackEnv`).
        start: ``"fixed"`` or ``"dynamic"``.
        task_kwargs: task kwargs passed through unchanged (``start_period``,
            ``lateral_jitter``, ``yaw_jitter``, reward magnitudes, ``time_limit`` ...).
        environment_kwargs: ``control.Environment`` kwargs.
        seed: task seed.

    Returns:
        A :class:`mjdrive.gym_env.TrackEnv` (Gymnasium API; ``physics``, ``dm_env``, ``task``,
        ``get_rng_state`` / ``set_rng_state`` for resume).
    """
    from mjdrive.gym_env import TrackEnv

    if start not in ("fixed", "dynamic"):
        raise ValueError(f"start={start!r} is unknown; use 'fixed' or 'dynamic'")
    kw = dict(task_kwargs or {})
    if seed is not None:
        kw["random"] = int(seed)
    if track == "procgen":  # mjdrive.procgen_env.PROCGEN_TRACK
        from mjdrive.procgen_env import ProcgenTrackEnv, split_set_options

        own, kw = split_set_options(kw)
        return ProcgenTrackEnv(
            f"{start}_start", **own, task_kwargs=kw, environment_kwargs=environment_kwargs
        )
    return TrackEnv(
        f"{start}_start", track, task_kwargs=kw, environment_kwargs=dict(environment_kwargs or {})
    )


def load_policy(source: str | os.PathLike, device: str = "cpu") -> Policy:
    """The greedy policy of a shipped policy, a checkpoint, an ONNX file or an SB3 model.

    Args:
        source: ``"pretrained:NAME"`` (a :class:`mjdrive.pretrained.PretrainedPolicy`, numpy);
            an ``.onnx`` file (:class:`mjdrive.onnx_policy.OnnxPolicy`, ONNX Runtime); a
            Stable-Baselines3 ``.zip`` or a trainer's ``.pt`` file or run folder, read by the
            loaders registered under the entry point group :data:`POLICY_LOADERS` (``sb3``
            and ``checkpoint``, both in ``mjdrive.train``).
        device: passed to the checkpoint and SB3 loaders (a torch device string).

    Raises:
        ValueError: an unknown pretrained name, a missing file, or no loader installed for
            the file's kind (the message says what to install).
    """
    path = str(source)
    if path.startswith(PRETRAINED_PREFIX):
        from mjdrive.pretrained import load

        return load(path[len(PRETRAINED_PREFIX) :])
    if path.endswith(".onnx"):
        from mjdrive.onnx_policy import OnnxPolicy

        return OnnxPolicy(path)
    kind, extra = ("sb3", "bench") if path.endswith(".zip") else ("checkpoint", "train")
    loaders = {ep.name: ep for ep in entry_points(group=POLICY_LOADERS)}
    if kind not in loaders:
        raise ValueError(
            f"reading {path} needs the trainer, which registers the entry point "
            f"{POLICY_LOADERS}:{kind}: pip install 'mjdrive[{extra}]' (an editable install: "
            "rerun pip install -e .), or pass pretrained:NAME"
        )
    policy: Policy = loaders[kind].load()(path, device)
    return policy


def evaluate_policy(
    policy_fn: Callable[[np.ndarray], Action],
    track: str = "paper",
    start: str = "fixed",
    episodes: int = 1,
    *,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    seed: int = 0,
    env: Any = None,
    trajectory: bool = True,
    on_step: Callable[[Any, int], None] | None = None,
) -> list[dict]:
    """Run ``episodes`` episodes of ``policy_fn`` and report the paper's evaluation metrics.

    Args:
        policy_fn: a :class:`Policy` (``obs -> action``); if it has a ``reset()`` method it
            is called at each episode start.
        track: track name or CSV path (ignored when ``env`` is given).
        start: ``"fixed"`` (the paper's evaluation) or ``"dynamic"``.
        episodes: number of episodes.
        task_kwargs: task kwargs (see :func:`make_env`).
        environment_kwargs: environment kwargs (``time_limit`` ...).
        seed: task seed.
        env: an existing Gymnasium env (reused, not closed): a
            :class:`mjdrive.gym_env.TrackEnv`, or any env (then only ``return`` and ``steps``).
        trajectory: also return ``x, y, arc_length`` arrays per episode (an env whose
            ``info`` reports no ``x`` gives none).
        on_step: ``callback(env, t)`` after the reset (t = 0) and after every step
            (video frames).

    Returns:
        One dict per episode. On an mjdrive env: ``distance`` (m), ``completed`` (full
        collision-free traversal), ``completion_time_min`` (sim minutes, NaN when not
        completed), ``return``, ``steps``, ``sim_time`` (s), ``start_arc_length``,
        ``collision``, ``stalled``, and with ``trajectory`` the arrays ``x``, ``y``,
        ``arc_length``. On another env: ``return`` and ``steps``.
    """
    own = env is None
    if own:
        env = make_env(track, start, task_kwargs, environment_kwargs, seed)
    results = []
    try:
        for _ in range(episodes):
            if hasattr(policy_fn, "reset"):
                policy_fn.reset()
            obs, info = env.reset()
            record = trajectory and "x" in info
            cols: list[list[float]] = [[info.get(k, np.nan)] for k in TRAJECTORY_KEYS]
            if on_step is not None:
                on_step(env, 0)
            ret, steps, done = 0.0, 0, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(policy_fn(obs))
                ret += reward
                steps += 1
                done = terminated or truncated
                if record:
                    for col, k in zip(cols, TRAJECTORY_KEYS, strict=True):
                        col.append(info.get(k, np.nan))
                if on_step is not None:
                    on_step(env, steps)
            res = _result(info, ret, steps)
            if record:
                res.update(
                    {
                        k: np.asarray(c, dtype=np.float64)
                        for k, c in zip(TRAJECTORY_KEYS, cols, strict=True)
                    }
                )
            results.append(res)
    finally:
        if own:
            env.close()
    return results


def _result(info: dict, ret: float, steps: int) -> dict:
    """The metrics of one finished episode from its last ``info``: the paper's on an mjdrive
    env (its info reports ``distance``), else the return and the length."""
    if "distance" not in info:
        return {"return": float(ret), "steps": int(steps)}
    completed = bool(info.get("goal", False)) and not bool(info.get("collision", False))
    sim_time = float(info.get("sim_time", np.nan))
    return {
        "distance": float(info.get("distance", np.nan)),
        "completed": completed,
        "completion_time_min": sim_time / 60.0 if completed else math.nan,
        "return": float(ret),
        "steps": steps,
        "sim_time": sim_time,
        "start_arc_length": float(info.get("start_arc_length", np.nan)),
        "collision": bool(info.get("collision", False)),
        "stalled": bool(info.get("stalled", False)),
    }


def evaluate_batch(
    act_batch: Callable[[np.ndarray], np.ndarray],
    envs: Any,
    *,
    seed: int | None = None,
    trajectory: bool = True,
) -> list[dict]:
    """One greedy episode in every env of a vector env, all driven at once.

    Many starts cost one batched forward pass per step instead of one per drive, and the
    env's threads step the cars together. A car whose episode has ended is paused
    (:meth:`TrackVectorEnv.pause`; in another vector env it keeps being stepped and its
    autoreset episode is ignored) until the last one ends.

    Args:
        act_batch: ``obs (n, obs_dim) -> actions (n,)``, e.g. :meth:`QPolicy.act_batch`.
        envs: a ``SAME_STEP``-autoreset vector env (:class:`mjdrive.vector.TrackVectorEnv`, a
            ``SyncVectorEnv`` of :class:`mjdrive.gym_env.TrackEnv`, or of any env: then only
            ``return`` and ``steps``), reused, not closed.
        seed: reset seed (env i gets ``seed + i``): the same seed gives the same starts.
        trajectory: also return ``x, y, arc_length`` arrays per episode (only from envs whose
            ``info`` reports them).

    Returns:
        One dict per env, as :func:`evaluate_policy`'s. Car i of a ``TrackVectorEnv`` seeded
        ``s`` gives the same episode as ``evaluate_policy`` on a single env seeded ``s + i``
        (the vector env is bit-identical to single envs).
    """
    n = int(envs.num_envs)
    obs, info = envs.reset(seed=seed)
    keys = TRAJECTORY_KEYS
    trajectory = trajectory and all(k in info for k in keys)
    tracks = [[[float(info[k][i])] for k in keys] for i in range(n)] if trajectory else []
    ret, steps = np.zeros(n), np.zeros(n, dtype=np.int64)
    results: list[dict | None] = [None] * n
    live = np.ones(n, dtype=bool)
    pause = getattr(envs, "pause", None)  # mjdrive.vector: ended cars cost no physics
    while live.any():
        obs, reward, terminated, truncated, info = envs.step(np.asarray(act_batch(obs)))
        ret[live] += np.asarray(reward)[live]
        steps[live] += 1
        ended = np.asarray(terminated) | np.asarray(truncated)
        fin = info.get("final_info", {})
        for i in np.flatnonzero(live):
            last = {k: v[i] for k, v in fin.items() if not k.startswith("_")} if ended[i] else None
            if trajectory:
                src = last if last is not None else {k: info[k][i] for k in keys}
                for col, k in zip(tracks[i], keys, strict=True):
                    col.append(float(src[k]))
            if last is not None:
                results[i] = _result(last, ret[i], int(steps[i]))
                live[i] = False
        if pause is not None and ended.any():
            pause(ended & ~live)
    out = [r for r in results if r is not None]
    if trajectory:
        for r, cols in zip(out, tracks, strict=True):
            r.update({k: np.asarray(c, dtype=np.float64) for k, c in zip(keys, cols, strict=True)})
    return out


def summarize(results: list[dict]) -> dict:
    """Aggregate :func:`evaluate_policy` results.

    mjdrive episodes: mean distance, all completed, mean completion time, mean return. Other
    envs' episodes: mean return and mean length.
    """
    if results and "distance" not in results[0]:
        return {
            "return": float(np.mean([r["return"] for r in results])),
            "length": float(np.mean([r["steps"] for r in results])),
        }
    times = [r["completion_time_min"] for r in results if r["completed"]]
    return {
        "distance": float(np.mean([r["distance"] for r in results])),
        "completed": bool(results) and all(r["completed"] for r in results),
        "completion_time_min": float(np.mean(times)) if times else math.nan,
        "return": float(np.mean([r["return"] for r in results])),
    }
