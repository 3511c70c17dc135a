"""Environment construction, greedy evaluation, policy loading, and the ``mjdrive-eval`` CLI.

``evaluate_policy`` runs whole episodes with a deterministic policy and reports, per episode,
the paper's evaluation metrics (section 5): distance travelled along the centerline, whether
the track was traversed completely without a collision, and the completion time in simulated
minutes.

Why one module of ~450 lines: ``mjdrive-eval``'s options (checkpoint, pretrained, scripted,
video, trace) all end in the same greedy episode loop and its report.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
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
    "summarize",
    "main",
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
        pretrained policy: its config and ``card``).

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
    try:
        q_net.load_state_dict(ckpt["q_net"])
    except RuntimeError as exc:
        from .checkpoint import CheckpointError

        raise CheckpointError(
            f"checkpoint {path}: weights do not fit the recorded network "
            f"({exc}); the file is damaged, retrain or use another copy"
        ) from exc
    meta = {k: ckpt.get(k) for k in ("config", "counters", "eval")}
    meta["path"] = path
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
            completed = bool(info.get("goal", False)) and not bool(info.get("collision", False))
            sim_time = float(info.get("sim_time", np.nan))
            res = {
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


def summarize(results: list[dict]) -> dict:
    """Aggregate :func:`evaluate_policy` results: mean distance, all completed, mean time."""
    times = [r["completion_time_min"] for r in results if r["completed"]]
    return {
        "distance": float(np.mean([r["distance"] for r in results])),
        "completed": bool(results) and all(r["completed"] for r in results),
        "completion_time_min": float(np.mean(times)) if times else math.nan,
        "return": float(np.mean([r["return"] for r in results])),
    }


class _ScriptedPolicy:
    """``mjdrive.controllers.PurePursuitController`` as an ``obs -> action`` policy."""

    def __init__(self, env, track: str) -> None:
        from mjdrive.controllers import PurePursuitController

        self.env = env
        self.controller = PurePursuitController(track)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, obs) -> int:
        return int(self.controller.act(self.env.physics))


# --- CLI -------------------------------------------------------------------------------------
def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjdrive-eval",
        description="Greedy evaluation of a trained DQN (or the scripted controller): distance, "
        "full collision-free traversal, completion time; optionally a video.",
    )
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--checkpoint", help="best.pt / checkpoint.pt, or a run folder")
    src.add_argument(
        "--pretrained",
        metavar="NAME",
        help="a policy shipped with mjdrive (mjdrive.pretrained.names(), e.g. "
        "paper-dynamic); runs in numpy, no torch needed",
    )
    src.add_argument(
        "--scripted",
        action="store_true",
        help="drive with mjdrive.controllers.PurePursuitController instead",
    )
    p.add_argument(
        "--start",
        choices=("fixed", "dynamic"),
        default="fixed",
        help="start protocol of the evaluation episodes (default: fixed)",
    )
    p.add_argument("--episodes", type=int, default=1, help="number of episodes (default: 1)")
    p.add_argument(
        "--track",
        default=None,
        help="track name or CSV (default: the checkpoint's track, else 'paper')",
    )
    p.add_argument(
        "--task-kwargs",
        type=json.loads,
        default=None,
        help="task kwargs JSON (default: the checkpoint's)",
    )
    p.add_argument(
        "--environment-kwargs",
        type=json.loads,
        default=None,
        help="environment kwargs JSON (default: the checkpoint's)",
    )
    p.add_argument("--seed", type=int, default=0, help="task seed (default: 0)")
    p.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    p.add_argument(
        "--video",
        default=None,
        metavar="OUT.mp4",
        help="write a video of the episodes to this file",
    )
    p.add_argument(
        "--camera", choices=("chase", "top"), default="chase", help="video camera (default: chase)"
    )
    p.add_argument("--width", type=int, default=320, help="video width (default: 320)")
    p.add_argument("--height", type=int, default=240, help="video height (default: 240)")
    p.add_argument(
        "--frame-skip", type=int, default=1, help="record every K-th control step (default: 1)"
    )
    p.add_argument(
        "--fps",
        type=float,
        default=None,
        help="video frames per second of sim time (default: the control rate over "
        "--frame-skip, one frame per step); above the control rate the extra frames "
        "come from the physics sub-steps: 50 (smooth, 5x the frames) with the "
        "default 0.1 s control step and 0.02 s physics step",
    )
    p.add_argument("--rays", action="store_true", help="draw the range-sensor rays in the video")
    p.add_argument(
        "--trace",
        default=None,
        metavar="OUT.csv",
        help="write one row per control step: state, observation, action and "
        "Q-values (columns: mjdrive.analysis.trace.TRACE_COLUMNS)",
    )
    p.add_argument("--json", action="store_true", help="print the results as JSON lines")
    return p


def main(argv: list[str] | None = None) -> int:
    """``mjdrive-eval``; returns the exit code."""
    args = _parser().parse_args(argv)
    if args.episodes <= 0 or args.frame_skip <= 0 or args.width <= 0 or args.height <= 0:
        print(
            "mjdrive-eval: error: --episodes, --frame-skip, --width and --height must be > 0",
            file=sys.stderr,
        )
        return 2
    cfg: dict = {}
    policy = None
    if args.checkpoint:
        try:
            policy = load_policy(args.checkpoint, args.device)
        except ValueError as exc:
            print(f"mjdrive-eval: error: {exc}", file=sys.stderr)
            return 2
        cfg = policy.meta.get("config") or {}
    elif args.pretrained:
        from mjdrive.pretrained import load

        try:
            policy = load(args.pretrained)
        except ValueError as exc:
            print(f"mjdrive-eval: error: {exc}", file=sys.stderr)
            return 2
        cfg = policy.meta.get("config") or {}
    track = args.track or cfg.get("track", "paper")
    task_kwargs = args.task_kwargs if args.task_kwargs is not None else cfg.get("task_kwargs", {})
    env_kwargs = (
        args.environment_kwargs
        if args.environment_kwargs is not None
        else cfg.get("environment_kwargs", {})
    )
    env = make_env(track, args.start, task_kwargs, env_kwargs, args.seed)
    if args.scripted:
        policy = _ScriptedPolicy(env, track)

    writer = None
    on_step = None
    smooth: Any = contextlib.nullcontext()
    if args.fps is not None and not args.video:
        env.close()
        print(
            "mjdrive-eval: error: --fps sets the frame rate of --video; add --video OUT.mp4",
            file=sys.stderr,
        )
        return 2
    if args.video:
        from mjdrive.render import VideoWriter, frames_per_step, render_frame, substep_frames

        per_step = 1
        fps = max(1, round(1.0 / (env.control_timestep * args.frame_skip)))
        if args.fps is not None:
            try:
                if args.frame_skip != 1:
                    raise ValueError(
                        f"give --fps or --frame-skip, not both (--fps {args.fps:g}, "
                        f"--frame-skip {args.frame_skip})"
                    )
                per_step = frames_per_step(args.fps, env.control_timestep, env.physics.timestep())
            except ValueError as exc:
                env.close()
                print(f"mjdrive-eval: error: {exc}", file=sys.stderr)
                return 2
            fps = args.fps
        writer = VideoWriter(args.video, fps)
        writer.__enter__()
        label = (
            "scripted"
            if args.scripted
            else args.pretrained or os.path.basename(str(args.checkpoint))
        )

        def frame(e, dt: float) -> None:
            """One frame; ``dt``: sim seconds since the last control step (sub-step frames)."""
            d = e.task.diagnostics
            text = (
                f"{label}  t={d.get('sim_time', 0.0) + dt:6.1f}s  "
                f"s={d.get('distance', 0.0):7.1f}m  v={d.get('speed', 0.0):4.1f}m/s"
            )
            writer.append(
                render_frame(
                    e.physics,
                    camera=args.camera,
                    width=args.width,
                    height=args.height,
                    fast=True,
                    rays=args.rays,
                    text=text,
                )
            )

        def on_step(e, t):
            if t % args.frame_skip == 0:
                frame(e, 0.0)

        smooth = substep_frames(env.physics, per_step, lambda _physics, dt: frame(env, dt))

    tracer = None
    if args.trace:
        from mjdrive.analysis.trace import TracingPolicy

        try:
            os.makedirs(os.path.dirname(os.path.abspath(args.trace)), exist_ok=True)
            with open(args.trace, "a"):
                pass
        except OSError as exc:
            env.close()
            print(
                f"mjdrive-eval: error: cannot write --trace {args.trace}: {exc}; "
                "choose a writable path",
                file=sys.stderr,
            )
            return 2

        tracer = TracingPolicy(policy)
        policy, video_step = tracer, on_step

        def on_step(e, t):
            tracer.on_step(e, t)
            if video_step is not None:
                video_step(e, t)

    try:
        with smooth:
            results = evaluate_policy(
                policy, track, args.start, args.episodes, env=env, trajectory=False, on_step=on_step
            )
    finally:
        if writer is not None:
            writer.__exit__(None, None, None)
        if tracer is not None:
            tracer.write_csv(args.trace)
        env.close()
    for i, r in enumerate(results, 1):
        if args.json:
            print(json.dumps({"episode": i, **r}))
        else:
            t = f"{r['completion_time_min']:.2f} min" if r["completed"] else "-"
            print(
                f"episode {i}: distance {r['distance']:.1f} m, "
                f"traversal {'yes' if r['completed'] else 'no'}, completion time {t}, "
                f"return {r['return']:.1f}, start {r['start_arc_length']:.1f} m"
            )
    s = summarize(results)
    if not args.json:
        t = f"{s['completion_time_min']:.2f} min" if s["completed"] else "-"
        print(
            f"mean distance {s['distance']:.1f} m, traversal "
            f"{'yes' if s['completed'] else 'no'}, completion time {t}"
        )
        if args.video:
            print(f"video: {args.video}")
        if args.trace:
            print(f"trace: {args.trace} ({len(tracer.rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
