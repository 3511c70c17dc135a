"""Offscreen rendering throughput: ms per frame by size, quality and camera.

    python benchmarks/render_speed.py [--track paper] [--frames 30]

Renders the given track with the car at the fixed start: 320x240 and 640x480, MuJoCo's
default visual settings and ``fast=True``, cameras ``top`` and ``chase``; also dm_control's
``physics.render`` for comparison, a full-lap video estimate (environment steps plus
frames at the given frame skips), and the cost of smooth videos: ``record_rollout`` of the
pure-pursuit driver at the control rate (10 fps) and at the physics sub-steps (50 fps),
in frames per wall second and wall seconds per simulated second. One run; prints the machine
and the GL renderer.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import mjdrive
from mjdrive import gl, render
from mjdrive.controllers import PurePursuitController

if __package__ in (None, ""):  # `python benchmarks/<this>.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.pairs import cpu_model  # noqa: E402


def _gl_renderer() -> str:
    try:
        from OpenGL import GL

        return GL.glGetString(GL.GL_RENDERER).decode()
    except Exception as err:  # noqa: BLE001 - informational only
        return f"unknown ({type(err).__name__})"


def _time(fn, frames: int) -> float:
    """Median ms per call after two warm-up calls."""
    fn()
    fn()
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--track", default="paper")
    parser.add_argument("--frames", type=int, default=30, help="timed frames per setting")
    parser.add_argument(
        "--lap-minutes",
        type=float,
        nargs="+",
        default=[11.0, 6.2],
        help="lap times (sim minutes) for the video estimate (paper: 11.0, 6.2)",
    )
    parser.add_argument("--frame-skip", type=int, nargs="+", default=[1, 2, 5])
    parser.add_argument(
        "--rollout-steps",
        type=int,
        default=100,
        help="control steps of each recorded rollout for the fps comparison (default 100)",
    )
    parser.add_argument(
        "--rollout-size",
        type=int,
        nargs=2,
        default=[640, 480],
        metavar=("W", "H"),
        help="frame size of the recorded rollouts (default 640 480)",
    )
    args = parser.parse_args()

    env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": args.track})
    env.reset()
    physics = env.physics
    render.render_frame(physics, "top", 64, 48)  # make a context current for the GL string
    print(
        f"machine: {cpu_model()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"
    )
    print(f"GL: MUJOCO_GL={gl.backend()}, renderer {_gl_renderer()}")
    print(f"track {args.track!r}: {physics.model.ngeom} geoms; median of {args.frames} frames\n")

    header = ("size", "camera", "default ms", "fast ms", "fast fps", "speed-up")
    print("{:>9} {:>6} {:>11} {:>8} {:>9} {:>9}".format(*header))
    fast_ms = {}
    for w, h in [(320, 240), (640, 480)]:
        for camera in ("top", "chase"):
            kw = {"camera": camera, "width": w, "height": h}
            slow = _time(lambda kw=kw: render.render_frame(physics, fast=False, **kw), args.frames)
            fast = _time(lambda kw=kw: render.render_frame(physics, fast=True, **kw), args.frames)
            fast_ms[(w, h, camera)] = fast
            size = f"{w}x{h}"
            fps, ratio = 1e3 / fast, slow / fast
            print(f"{size:>9} {camera:>6} {slow:11.1f} {fast:8.1f} {fps:9.0f} {ratio:8.1f}x")

    overlay = _time(
        lambda: render.render_frame(
            physics,
            "chase",
            640,
            480,
            rays=True,
            text={"distance": 123.4, "speed": 9.9},
            checkpoint=(0.0, 0.0),
            d_max=env.task.d_max,
        ),
        args.frames,
    )
    print(f"\n640x480 chase fast + rays + text + marker: {overlay:.1f} ms")
    dm_ms = _time(lambda: physics.render(240, 320, camera_id="chase"), max(5, args.frames // 3))
    print(f"dm_control physics.render 320x240 chase (its defaults): {dm_ms:.1f} ms")

    controller = PurePursuitController(env.task.track)
    controller.reset()
    timestep = env.reset()
    steps, t0 = 0, time.perf_counter()
    while steps < 300 and not timestep.last():
        timestep = env.step(controller.act(physics))
        steps += 1
    step_ms = 1e3 * (time.perf_counter() - t0) / steps
    dt = env.control_timestep()
    print(f"\nenv.step + controller: {step_ms:.2f} ms per control step ({dt:.2f} s of sim time)")
    print("full-lap video estimate (640x480 chase, fast; wall time = steps + frames):")
    for minutes in args.lap_minutes:
        n_steps = minutes * 60 / dt
        for skip in args.frame_skip:
            frames = n_steps / skip
            wall = (n_steps * step_ms + frames * fast_ms[(640, 480, "chase")]) / 1e3
            print(
                f"  lap {minutes:4.1f} min, frame skip {skip}: {frames:6.0f} frames at "
                f"{1 / (dt * skip):4.1f} fps -> {wall:5.0f} s wall"
            )
    _smooth_cost(env, args.rollout_steps, *args.rollout_size)


def _smooth_cost(env, steps: int, width: int, height: int) -> None:
    """Record the same rollout at each valid fps: what smooth videos cost."""
    rates = render.valid_fps(env.control_timestep(), env.physics.timestep())
    print(
        f"\nrecord_rollout, {steps} control steps, {width}x{height} chase, fast, rays + HUD "
        "(wall time = steps + frames + encoding):"
    )
    print(
        "{:>6} {:>7} {:>8} {:>9} {:>14}".format(
            "fps", "frames", "wall s", "frames/s", "wall s/sim s"
        )
    )
    env.reset()
    render.render_frame(env.physics, "chase", width, height, rays=True, text="warm-up")
    with tempfile.TemporaryDirectory() as tmp:
        for fps in rates:
            controller = PurePursuitController(env.task.track)
            controller.reset()
            summary = render.record_rollout(
                env,
                lambda ts, physics, c=controller: c.act(physics),
                Path(tmp) / f"fps{fps:g}.mp4",
                width=width,
                height=height,
                max_steps=steps,
                fps=fps,
            )
            wall, sim = summary["wall_time"], summary["sim_time"]
            print(
                f"{fps:6g} {summary['frames']:7d} {wall:8.2f} "
                f"{summary['frames'] / wall:9.1f} {wall / sim:14.3f}"
            )


if __name__ == "__main__":
    main()
