"""Offscreen rendering throughput: ms per frame by size, quality and camera.

    python benchmarks/render_speed.py [--track paper] [--frames 30]

Renders the given track with the car at the fixed start: 320x240 and 640x480, MuJoCo's
default visual settings and ``fast=True``, cameras ``top`` and ``chase``; also dm_control's
``physics.render`` for comparison, and a full-lap video estimate (environment steps plus
frames at the given frame skips). One run; prints the machine and the GL renderer.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import mjdrive
from mjdrive import gl, render
from mjdrive.controllers import PurePursuitController


def _cpu() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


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
    args = parser.parse_args()

    env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": args.track})
    env.reset()
    physics = env.physics
    render.render_frame(physics, "top", 64, 48)  # make a context current for the GL string
    print(f"machine: {_cpu()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}")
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


if __name__ == "__main__":
    main()
