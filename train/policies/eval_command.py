"""``mjdrive-eval``: greedy drives of a checkpoint, a shipped policy or the scripted driver.

Apart from :mod:`mjdrive.evaluation` (the library: env construction, greedy episodes) and
:mod:`mjdrive.train.policies.torch_policy` (checkpoint loading) so that each reads on its
own. Options:
``--checkpoint`` / ``--pretrained`` / ``--scripted``, ``--video`` (with ``--fps`` for smooth
frames), ``--trace``, ``--json``; ``--env-id`` (or a checkpoint trained with one) evaluates
on any Gymnasium env, reporting return and length.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from typing import Any

from mjdrive.train.policies.torch_policy import load_policy

from mjdrive.evaluation import ScriptedPolicy, evaluate_policy, make_env, summarize

__all__ = ["main"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjdrive-eval",
        description="Greedy evaluation of a trained DQN (or the scripted controller): distance, "
        "full collision-free traversal, completion time; optionally a video.",
    )
    _add_policy_options(p)
    _add_episode_options(p)
    _add_output_options(p)
    return p


def _add_policy_options(p: argparse.ArgumentParser) -> None:
    """What drives: ``--checkpoint``, ``--pretrained`` or ``--scripted`` (one of them)."""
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


def _add_episode_options(p: argparse.ArgumentParser) -> None:
    """Where and how often it drives: start, env, episodes, track, kwargs, seed, device."""
    p.add_argument(
        "--start",
        choices=("fixed", "dynamic"),
        default="fixed",
        help="start protocol of the evaluation episodes (default: fixed)",
    )
    p.add_argument(
        "--env-id",
        default=None,
        help="evaluate on this Gymnasium env (gymnasium.make) instead of the mjdrive task "
        "(default: the checkpoint's --env-id, else the mjdrive task); reports return and length",
    )
    p.add_argument(
        "--env-kwargs",
        type=json.loads,
        default=None,
        help="--env-id: gymnasium.make kwargs JSON (default: the checkpoint's)",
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


def _add_output_options(p: argparse.ArgumentParser) -> None:
    """What it writes besides the summary: ``--video`` and its frames, ``--trace``, ``--json``."""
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


class _UsageError(Exception):
    """A bad combination of options, found once the env exists: exit status 2."""


def _error(message: str) -> int:
    print(f"mjdrive-eval: error: {message}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    """``mjdrive-eval``; returns the exit code."""
    args = _parser().parse_args(argv)
    if args.episodes <= 0 or args.frame_skip <= 0 or args.width <= 0 or args.height <= 0:
        return _error("--episodes, --frame-skip, --width and --height must be > 0")
    try:
        policy, cfg = _load_source(args)
    except ValueError as exc:
        return _error(str(exc))
    env_id = args.env_id if args.env_id is not None else cfg.get("env_id", "")
    if env_id:
        return _main_gym(args, policy, env_id, cfg)
    track = args.track or cfg.get("track", "paper")
    task_kwargs = args.task_kwargs if args.task_kwargs is not None else cfg.get("task_kwargs", {})
    env_kwargs = (
        args.environment_kwargs
        if args.environment_kwargs is not None
        else cfg.get("environment_kwargs", {})
    )
    env = make_env(track, args.start, task_kwargs, env_kwargs, args.seed)
    if args.scripted:
        policy = ScriptedPolicy(env, track)
    try:
        writer, on_step, smooth = _video(args, env)
        tracer, policy, on_step = _tracer(args, policy, on_step)
    except _UsageError as exc:
        env.close()
        return _error(str(exc))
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
    _print_results(args, results, tracer)
    return 0


def _load_source(args: argparse.Namespace) -> tuple[Any, dict]:
    """``(policy, its training config)`` of ``--checkpoint`` / ``--pretrained``; for
    ``--scripted`` ``(None, {})`` (its policy needs the env).

    Raises:
        ValueError: an unreadable checkpoint or an unknown pretrained name.
    """
    if args.checkpoint:
        policy = load_policy(args.checkpoint, args.device)
        return policy, policy.meta.get("config") or {}
    if args.pretrained:
        from mjdrive.pretrained import load

        policy = load(args.pretrained)
        return policy, policy.meta.get("config") or {}
    return None, {}


def _video(args: argparse.Namespace, env: Any) -> tuple[Any, Any, Any]:
    """``(writer, on_step, sub-step context)`` of ``--video``: an open writer (or ``None``),
    the per-step frame hook (or ``None``) and the context that renders the ``--fps``
    sub-step frames (a null one without ``--video``).

    Raises:
        _UsageError: ``--fps`` without ``--video``, or with ``--frame-skip``, or a rate
            the physics step cannot give.
    """
    if args.fps is not None and not args.video:
        raise _UsageError("--fps sets the frame rate of --video; add --video OUT.mp4")
    if not args.video:
        return None, None, contextlib.nullcontext()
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
            raise _UsageError(str(exc)) from None
        fps = args.fps
    writer = VideoWriter(args.video, fps)
    writer.__enter__()
    label = (
        "scripted" if args.scripted else args.pretrained or os.path.basename(str(args.checkpoint))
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
    return writer, on_step, smooth


def _tracer(args: argparse.Namespace, policy: Any, video_step: Any) -> tuple[Any, Any, Any]:
    """``(tracer, policy, on_step)`` of ``--trace``: the policy wrapped in a
    :class:`~mjdrive.analysis.trace.TracingPolicy` and an ``on_step`` that records its row,
    then runs the video's ``video_step``; without ``--trace`` ``(None, policy, video_step)``.

    Raises:
        _UsageError: the trace file cannot be written.
    """
    if not args.trace:
        return None, policy, video_step
    from mjdrive.analysis.trace import TracingPolicy

    try:
        os.makedirs(os.path.dirname(os.path.abspath(args.trace)), exist_ok=True)
        with open(args.trace, "a"):
            pass
    except OSError as exc:
        raise _UsageError(
            f"cannot write --trace {args.trace}: {exc}; choose a writable path"
        ) from None

    tracer = TracingPolicy(policy)

    def on_step(e, t):
        tracer.on_step(e, t)
        if video_step is not None:
            video_step(e, t)

    return tracer, tracer, on_step


def _print_results(args: argparse.Namespace, results: list[dict], tracer: Any) -> None:
    """Each episode's line (or JSON line), then the summary and the files written."""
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


def _main_gym(args: argparse.Namespace, policy: Any, env_id: str, cfg: dict) -> int:
    """``mjdrive-eval`` on another Gymnasium env: greedy episodes, their return and length."""
    from mjdrive.train.actor_learner.envs import check_spaces, gym_env_fn

    unsupported = [
        opt
        for opt, given in (
            ("--scripted", args.scripted),
            ("--video", args.video),
            ("--trace", args.trace),
            ("--fps", args.fps is not None),
        )
        if given
    ]
    if unsupported:
        print(
            f"mjdrive-eval: error: {', '.join(unsupported)} drive(s) the mjdrive track; "
            f"not available with --env-id {env_id}",
            file=sys.stderr,
        )
        return 2
    env_kwargs = args.env_kwargs if args.env_kwargs is not None else cfg.get("env_kwargs", {})
    try:
        env = gym_env_fn(env_id, env_kwargs)("fixed", args.seed)
        check_spaces(env.observation_space, env.action_space, env_id)
    except ValueError as exc:
        print(f"mjdrive-eval: error: {exc}", file=sys.stderr)
        return 2
    try:
        results = evaluate_policy(policy, episodes=args.episodes, env=env, trajectory=False)
    finally:
        env.close()
    for i, r in enumerate(results, 1):
        if args.json:
            print(json.dumps({"episode": i, **r}))
        else:
            print(f"episode {i}: return {r['return']:.1f}, length {r['steps']}")
    s = summarize(results)
    if not args.json:
        print(f"{env_id}: mean return {s['return']:.1f}, mean length {s['length']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
