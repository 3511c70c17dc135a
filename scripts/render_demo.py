"""Write the README's demo clips: a pure-pursuit lap of ``oval`` and a minute of ``paper``.

    MUJOCO_GL=egl python scripts/render_demo.py [--out docs] [--quick] [--fps 50]

Chase camera, 480x360, with rays, the next checkpoint and the HUD. ``--quick`` writes 5 s
clips (a smoke test); ``--fps 50`` renders the physics sub-steps too (smooth, 5x the frames).
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import mjdrive
from mjdrive.controllers import PurePursuitController
from mjdrive.render import frames_per_step, record_rollout

#: (track, file, camera, (width, height), seconds of sim time; None: the whole episode)
CLIPS = [
    ("oval", "lap_oval.mp4", "chase", (480, 360), None),
    ("paper", "clip_paper.mp4", "chase", (480, 360), 60.0),
]


def demo(
    out_dir: str | os.PathLike = "docs", quick: bool = False, fps: float | None = None
) -> list[dict[str, Any]]:
    """Record the demo clips.

    Args:
        out_dir: folder for ``lap_oval.mp4`` and ``clip_paper.mp4``.
        quick: 5 s of sim time each (for smoke tests).
        fps: frames per second (see :func:`mjdrive.render.record_rollout`); ``None``: one
            frame per control step.

    Returns:
        The :func:`~mjdrive.render.record_rollout` summaries, with ``track`` and ``bytes``.
    """
    out = Path(out_dir)
    summaries = []
    for track_name, name, camera, (w, h), seconds in CLIPS:
        env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": track_name})
        controller = PurePursuitController(env.task.track)
        controller.reset()
        limit = 5.0 if quick else seconds
        max_steps = None if limit is None else int(limit / env.control_timestep())

        def policy(ts, physics, c=controller) -> int:
            return c.act(physics)

        summary = record_rollout(
            env,
            policy,
            out / name,
            camera=camera,
            width=w,
            height=h,
            max_steps=max_steps,
            fps=fps,
            quality=4,
        )
        summary["track"] = track_name
        summary["bytes"] = (out / name).stat().st_size
        print(
            f"{out / name}: {summary['frames']} frames at {summary['fps']:g} fps, "
            f"{summary['bytes'] / 1e6:.2f} MB, distance {summary['distance']}, "
            f"goal {summary['goal']}, sim {summary['sim_time']:.1f} s, "
            f"wall {summary['wall_time']:.1f} s"
        )
        summaries.append(summary)
    return summaries


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="docs", help="output folder (default: docs)")
    parser.add_argument("--quick", action="store_true", help="5 s clips (smoke test)")
    parser.add_argument(
        "--fps", type=float, default=None, help="frames/s: 10 (default, control rate) or 50"
    )
    args = parser.parse_args(argv)
    if args.fps is not None:  # check before any clip is recorded
        env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": CLIPS[0][0]})
        try:
            frames_per_step(args.fps, env.control_timestep(), env.physics.timestep())
        except ValueError as err:
            parser.error(str(err))
    demo(args.out, quick=args.quick, fps=args.fps)


if __name__ == "__main__":
    main()
