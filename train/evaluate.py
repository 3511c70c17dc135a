"""Environment construction, greedy evaluation, policy loading, and the ``mjdrive-eval`` CLI.

``evaluate_policy`` runs whole episodes with a deterministic policy and reports, per episode,
the paper's evaluation metrics (section 5): distance travelled along the centerline, whether
the track was traversed completely without a collision, and the completion time in simulated
minutes.

The ``mjdrive-eval`` CLI is :mod:`mjdrive.train.eval_cli`.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # torch is imported where it is used: `mjdrive-eval --pretrained` needs none
    import torch

    from .q_network import QNetwork

__all__ = [
    "make_env",
    "resolve_device",
    "GreedyPolicy",
    "load_policy",
    "evaluate_policy",
    "evaluate_batch",
    "summarize",
    "PRETRAINED_PREFIX",
]

#: ``load_policy("pretrained:paper-dynamic")`` loads a policy shipped in mjdrive.pretrained.
PRETRAINED_PREFIX = "pretrained:"


def make_env(
    track: str,
    start: str = "fixed",
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    seed: int | None = None,
):
    """Build one environment for protocol ``start`` (``"fixed"`` / ``"dynamic"``).

    Args:
        track: track name or CSV path.
        start: ``"fixed"`` or ``"dynamic"``.
        task_kwargs: task kwargs passed through unchanged (``start_period``,
            ``lateral_jitter``, ``yaw_jitter``, reward magnitudes, ``time_limit`` ...).
        environment_kwargs: ``control.Environment`` kwargs.
        seed: task seed.

    Returns:
        A :class:`mjdrive.gym.TrackEnv` (Gymnasium API; ``physics``, ``dm_env``, ``task``,
        ``get_rng_state`` / ``set_rng_state`` for resume).
    """
    from mjdrive.gym import TrackEnv

    if start not in ("fixed", "dynamic"):
        raise ValueError(f"start={start!r} is unknown; use 'fixed' or 'dynamic'")
    kw = dict(task_kwargs or {})
    if seed is not None:
        kw["random"] = int(seed)
    return TrackEnv(
        f"{start}_start", track, task_kwargs=kw, environment_kwargs=dict(environment_kwargs or {})
    )


def resolve_device(device: str = "auto") -> torch.device:
    """``'auto'`` -> cuda if available else cpu; otherwise ``torch.device(device)``.

    Raises:
        ValueError: a CUDA device was asked for but torch sees no GPU.
    """
    import torch

    if device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    dev = torch.device(device)
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(
            f"device={device!r} but torch.cuda.is_available() is False; "
            "use --device cpu (or auto), or install a CUDA build of torch"
        )
    return dev


class GreedyPolicy:
    """``obs -> argmax_a Q(obs, a)`` around a :class:`QNetwork`.

    Calling it with one observation returns an ``int``; :meth:`act_batch` takes ``(n, obs_dim)``.
    """

    def __init__(
        self, q_net: QNetwork, device: torch.device | str = "cpu", meta: dict | None = None
    ) -> None:
        import torch

        self.device = torch.device(device)
        self.q_net = q_net.to(self.device).eval()
        self.meta = meta or {}

    def _q(self, obs: np.ndarray) -> torch.Tensor:
        import torch

        x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
        with torch.inference_mode():
            return self.q_net(x.reshape(-1, self.q_net.obs_dim))

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return self._q(obs).argmax(dim=1).cpu().numpy()

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(obs, a) for every action of one observation, as float64 (traces)."""
        return self._q(obs)[0].double().cpu().numpy()

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.act_batch(obs)[0])


def load_policy(checkpoint_path: str | os.PathLike, device: str = "cpu") -> GreedyPolicy:
    """Load the greedy policy of a ``checkpoint.pt`` / ``best.pt`` (or a run folder's best.pt).

    Args:
        checkpoint_path: a ``.pt`` file, a run folder (``best.pt`` then ``checkpoint.pt``), or
            ``"pretrained:NAME"`` for a policy shipped in :mod:`mjdrive.pretrained` (as torch).
        device: torch device string (``"auto"`` allowed).

    Returns:
        A :class:`GreedyPolicy`; ``.meta`` holds the checkpoint's config and counters (for a
        pretrained policy: its config and ``card``) and ``weights``, the entry loaded: the
        ``--policy-ema`` average ``q_net_policy`` of a checkpoint.pt that has one (what the
        run evaluated), else ``q_net``.

    Raises:
        CheckpointError: missing, corrupt or incompatible file (message names the file).
        ValueError: an unknown pretrained name (the message lists the shipped ones).
    """
    from .checkpoint import load_checkpoint
    from .q_network import QNetwork

    path = str(checkpoint_path)
    if path.startswith(PRETRAINED_PREFIX):
        from .ship import pretrained_q_network

        q_net, meta = pretrained_q_network(path[len(PRETRAINED_PREFIX) :])
        return GreedyPolicy(q_net, resolve_device(device), meta)
    if os.path.isdir(path):
        for name in ("best.pt", "checkpoint.pt"):
            if os.path.isfile(os.path.join(path, name)):
                path = os.path.join(path, name)
                break
    ckpt = load_checkpoint(path)
    q_net = QNetwork(int(ckpt["obs_dim"]), int(ckpt["n_actions"]), ckpt["hidden"])
    # a --policy-ema run evaluates, keeps and ships the average, not the online network
    weights = "q_net_policy" if "q_net_policy" in ckpt else "q_net"
    try:
        q_net.load_state_dict(ckpt[weights])
    except RuntimeError as exc:
        from .checkpoint import CheckpointError

        raise CheckpointError(
            f"checkpoint {path}: weights do not fit the recorded network "
            f"({exc}); the file is damaged, retrain or use another copy"
        ) from exc
    meta = {k: ckpt.get(k) for k in ("config", "counters", "eval")}
    meta["path"] = path
    meta["weights"] = weights
    return GreedyPolicy(q_net, resolve_device(device), meta)


def evaluate_policy(
    policy_fn: Callable[[np.ndarray], int],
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
        policy_fn: ``obs -> action``; if it has a ``reset()`` method it is called at each
            episode start.
        track: track name or CSV path (ignored when ``env`` is given).
        start: ``"fixed"`` (the paper's evaluation) or ``"dynamic"``.
        episodes: number of episodes.
        task_kwargs: task kwargs (see :func:`make_env`).
        environment_kwargs: environment kwargs (``time_limit`` ...).
        seed: task seed.
        env: an existing env with the :class:`mjdrive.gym.TrackEnv` interface (reused, not closed).
        trajectory: also return ``x, y, arc_length`` arrays per episode.
        on_step: ``callback(env, t)`` after the reset (t = 0) and after every step
            (video frames).

    Returns:
        One dict per episode: ``distance`` (m), ``completed`` (full collision-free traversal),
        ``completion_time_min`` (sim minutes, NaN when not completed), ``return``, ``steps``,
        ``sim_time`` (s), ``start_arc_length``, ``collision``, ``stalled``, and with
        ``trajectory`` the arrays ``x``, ``y``, ``arc_length``.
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
            xs, ys, ss = (
                [info.get("x", np.nan)],
                [info.get("y", np.nan)],
                [info.get("arc_length", np.nan)],
            )
            if on_step is not None:
                on_step(env, 0)
            ret, steps, done = 0.0, 0, False
            while not done:
                obs, reward, terminated, truncated, info = env.step(policy_fn(obs))
                ret += reward
                steps += 1
                done = terminated or truncated
                if trajectory:
                    xs.append(info.get("x", np.nan))
                    ys.append(info.get("y", np.nan))
                    ss.append(info.get("arc_length", np.nan))
                if on_step is not None:
                    on_step(env, steps)
            res = _result(info, ret, steps)
            if trajectory:
                res.update(
                    x=np.asarray(xs, dtype=np.float64),
                    y=np.asarray(ys, dtype=np.float64),
                    arc_length=np.asarray(ss, dtype=np.float64),
                )
            results.append(res)
    finally:
        if own:
            env.close()
    return results


def _result(info: dict, ret: float, steps: int) -> dict:
    """The paper's metrics of one finished episode from its last ``info``."""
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
        act_batch: ``obs (n, obs_dim) -> actions (n,)``, e.g. :meth:`GreedyPolicy.act_batch`.
        envs: a ``SAME_STEP``-autoreset vector env (:class:`mjdrive.vector.TrackVectorEnv`, or
            a ``SyncVectorEnv`` of :class:`mjdrive.gym.TrackEnv`), reused, not closed.
        seed: reset seed (env i gets ``seed + i``): the same seed gives the same starts.
        trajectory: also return ``x, y, arc_length`` arrays per episode.

    Returns:
        One dict per env, as :func:`evaluate_policy`'s. Car i of a ``TrackVectorEnv`` seeded
        ``s`` gives the same episode as ``evaluate_policy`` on a single env seeded ``s + i``
        (the vector env is bit-identical to single envs).
    """
    n = int(envs.num_envs)
    obs, info = envs.reset(seed=seed)
    keys = ("x", "y", "arc_length")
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
    """Aggregate :func:`evaluate_policy` results: mean distance, all completed, mean time."""
    times = [r["completion_time_min"] for r in results if r["completed"]]
    return {
        "distance": float(np.mean([r["distance"] for r in results])),
        "completed": bool(results) and all(r["completed"] for r in results),
        "completion_time_min": float(np.mean(times)) if times else math.nan,
        "return": float(np.mean([r["return"] for r in results])),
    }


if __name__ == "__main__":  # `python -m mjdrive.train.evaluate` is `mjdrive-eval`, as before
    import sys

    from .eval_cli import main

    sys.exit(main())
