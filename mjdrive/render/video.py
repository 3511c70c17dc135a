"""Videos: an H.264/GIF writer, frames at physics sub-steps, and whole recorded rollouts.

By default a rollout gets one frame per control step (10 fps at the 0.1 s control step),
which costs one render per agent decision. ``fps=`` asks for frames between control steps
too, at the physics sub-steps (up to 50 fps with the 0.02 s physics step): the control step's
physics is then advanced in chunks of sub-steps with a frame after each chunk. The chunks
make the same MuJoCo calls in the same order as one ``physics.step(n)``, so the trajectory is
the same bit for bit (tests/test_render.py checks it).
"""

from __future__ import annotations

import contextlib
import math
import numbers
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import imageio
import numpy as np

from mjdrive.render.context import render_frame
from mjdrive.render.overlay import hud_text, next_checkpoint_xy

__all__ = [
    "VideoWriter",
    "frames_per_step",
    "record_rollout",
    "substep_frames",
    "valid_fps",
]


class VideoWriter:
    """Write RGB frames to an H.264 ``.mp4`` (or an animated ``.gif``).

    Use as a context manager::

        fps = 1.0 / (env.control_timestep() * frame_skip)
        with VideoWriter("lap.mp4", fps) as video:
            video.append(render_frame(env.physics))

    Frames with an odd width or height are padded by one edge row/column (H.264 in
    ``yuv420p`` needs even sizes); even sizes are written unchanged.

    Args:
        path: output file; the suffix picks the format (``.mp4``/``.mkv``/``.mov``: libx264;
            ``.gif``: Pillow, frames kept in memory until close).
        fps: frames per second of *simulated* time: ``1 / control_timestep / frame_skip``.
        quality: libx264 quality 0 (worst) to 10 (best); imageio's default is 5.
    """

    def __init__(self, path: str | os.PathLike, fps: float, quality: float | None = 5):
        if not fps or fps <= 0:
            raise ValueError(f"fps must be positive, got {fps!r}")
        self.path = Path(path)
        self.fps = float(fps)
        self.quality = quality
        self.frames = 0
        self.shape: tuple[int, ...] | None = None
        self._writer: Any = None
        self._gif_frames: list[np.ndarray] | None = None

    def __enter__(self) -> VideoWriter:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
        """Create the file (and its folder); :meth:`append` calls it if you did not."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.suffix.lower() == ".gif":
            self._gif_frames = []
            return
        self._writer = imageio.get_writer(
            str(self.path),
            format="FFMPEG",
            mode="I",
            fps=self.fps,
            codec="libx264",
            quality=self.quality,
            pixelformat="yuv420p",
            macro_block_size=1,
            ffmpeg_log_level="error",
        )

    def append(self, frame: np.ndarray) -> None:
        """Add one ``(H, W, 3)`` uint8 frame; every frame must have the first one's size."""
        frame = np.asarray(frame)
        if frame.ndim != 3 or frame.shape[2] != 3 or frame.dtype != np.uint8:
            raise ValueError(f"expected an (H, W, 3) uint8 frame, got {frame.dtype} {frame.shape}")
        if self.shape is None:
            self.shape = frame.shape
        elif frame.shape != self.shape:
            raise ValueError(f"frame size {frame.shape} differs from the first {self.shape}")
        if self._writer is None and self._gif_frames is None:
            self.open()
        if self._gif_frames is not None:
            self._gif_frames.append(frame.copy())
        else:
            h, w = frame.shape[:2]
            if h % 2 or w % 2:
                frame = np.pad(frame, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
            self._writer.append_data(frame)
        self.frames += 1

    def close(self) -> None:
        """Finish the file (a GIF is written only now)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._gif_frames is not None:
            frames, self._gif_frames = self._gif_frames, None
            if frames:
                import imageio.v3 as iio

                iio.imwrite(self.path, np.stack(frames), duration=1000.0 / self.fps, loop=0)


# ---------------------------------------------------------------------- sub-step frames
def _n_sub_steps(control_timestep: float, physics_timestep: float) -> int:
    return max(1, round(float(control_timestep) / float(physics_timestep)))


def valid_fps(control_timestep: float, physics_timestep: float) -> list[float]:
    """The frame rates :func:`frames_per_step` accepts, lowest first.

    A frame rate is valid when its frames fall on physics sub-steps evenly spread over each
    control step: the control rate times a divisor of the sub-step count (10 and 50 fps for
    the default 0.1 s control step and 0.02 s physics step).

    Args:
        control_timestep: seconds per control step (``env.control_timestep()``).
        physics_timestep: seconds per physics step (``env.physics.timestep()``).

    Returns:
        Frames per second of simulated time.
    """
    n = _n_sub_steps(control_timestep, physics_timestep)
    return [d / float(control_timestep) for d in range(1, n + 1) if n % d == 0]


def frames_per_step(fps: float, control_timestep: float, physics_timestep: float) -> int:
    """How many frames each control step yields at ``fps``.

    Args:
        fps: frames per second of simulated time.
        control_timestep: seconds per control step.
        physics_timestep: seconds per physics step.

    Returns:
        A divisor of the sub-step count: 1 at the control rate, the sub-step count at the
        physics rate.

    Raises:
        ValueError: ``fps`` is not one of :func:`valid_fps` (the message lists them).
    """
    rates = valid_fps(control_timestep, physics_timestep)
    for rate in rates:
        if (
            isinstance(fps, numbers.Real)
            and not isinstance(fps, bool)
            and math.isclose(float(fps), rate, rel_tol=1e-6)
        ):
            return round(rate * float(control_timestep))
    listed = ", ".join(f"{r:g}" for r in rates)
    raise ValueError(
        f"fps={fps!r} does not put frames on the physics sub-steps: with a "
        f"{control_timestep:g} s control step and a {physics_timestep:g} s physics step the "
        f"valid values are {listed} (the control rate times a divisor of the "
        f"{_n_sub_steps(control_timestep, physics_timestep)} sub-steps)"
    )


@contextlib.contextmanager
def substep_frames(
    physics, frames_per_step: int, on_frame: Callable[[Any, float], None]
) -> Iterator[None]:
    """While active, call ``on_frame`` between the physics sub-steps of every control step.

    ``physics.step(n)`` (what ``env.step`` calls, once per control step) is replaced by
    ``frames_per_step`` calls of ``physics.step(n // frames_per_step)``, with
    ``on_frame(physics, dt)`` after each but the last (the caller renders that one after
    ``env.step`` returns, with the task's updated diagnostics); ``dt`` is the simulated time
    since the control step began. For mjdrive's track ``Physics`` a wall contact in any chunk
    is kept in ``hit_wall``, and a divergence stops the remaining chunks, as in one call.

    Args:
        physics: the environment's physics (``env.physics``).
        frames_per_step: from :func:`frames_per_step`; 1 leaves stepping untouched.
        on_frame: ``on_frame(physics, dt)``; it must not change the physics state.

    Yields:
        Nothing; stepping is restored on exit.
    """
    if frames_per_step <= 1:
        yield
        return
    if "step" in vars(physics):
        raise RuntimeError("substep_frames is already active on this physics")
    step = physics.step

    def stepping(nstep: int = 1) -> None:
        if nstep % frames_per_step:
            raise ValueError(
                f"{nstep} physics steps per control step cannot be split into "
                f"{frames_per_step} frames"
            )
        chunk = nstep // frames_per_step
        t0 = float(physics.data.time)
        diverged = getattr(physics, "diverged", False)
        hit = False
        for i in range(frames_per_step):
            step(chunk)
            hit = hit or bool(getattr(physics, "hit_wall", False))
            if not diverged and getattr(physics, "diverged", False):
                break
            if i < frames_per_step - 1:
                on_frame(physics, float(physics.data.time) - t0)
        if hasattr(physics, "hit_wall"):
            physics.hit_wall = hit

    physics.step = stepping
    try:
        yield
    finally:
        del physics.step


# ---------------------------------------------------------------------- rollouts
def record_rollout(
    env,
    policy: Callable[[Any, Any], Any],
    path: str | os.PathLike,
    camera: str | int = "chase",
    width: int = 320,
    height: int = 240,
    frame_skip: int = 1,
    max_steps: int | None = None,
    *,
    fps: float | None = None,
    fast: bool = True,
    rays: bool = True,
    hud: bool = True,
    quality: float | None = 5,
) -> dict[str, Any]:
    """Run one episode of a dm_control environment and write it as a video.

    Args:
        env: a ``dm_control.rl.control.Environment`` (e.g. ``mjdrive.suite.load(...)``).
        policy: ``policy(timestep, physics) -> action``.
        path: video file (``.mp4`` or ``.gif``).
        camera: camera name or id.
        width: frame width.
        height: frame height.
        frame_skip: keep one frame every ``frame_skip`` control steps; the video plays in
            real (simulated) time at ``1 / control_timestep / frame_skip`` frames/s.
        max_steps: stop after this many control steps even if the episode goes on.
        fps: frames per second of simulated time, one of :func:`valid_fps` (10 or 50 by
            default); above the control rate the extra frames come from the physics
            sub-steps. ``None``: the control rate over ``frame_skip`` (one frame per kept
            control step, the cheapest).
        fast: fast rendering settings (see :func:`render_frame`).
        rays: draw the range rays and the next checkpoint.
        hud: burn distance, speed and sim time (from ``env.task.diagnostics``) into frames;
            between control steps the clock runs on and distance and speed are the last
            control step's.
        quality: video quality 0-10.

    Returns:
        ``{"frames", "steps", "distance", "goal", "collision", "sim_time", "fps",
        "wall_time", "path"}``; ``distance``/``goal``/``collision`` come from the task's
        diagnostics (``None`` if it has none).

    Raises:
        ValueError: ``fps`` is not a valid rate, or is given with ``frame_skip`` > 1.
    """
    frame_skip = max(1, int(frame_skip))
    physics = env.physics
    per_step, fps = _rollout_rate(env, frame_skip, fps)
    t0 = time.perf_counter()
    timestep = env.reset()
    steps = 0

    def frame(dt: float = 0.0) -> np.ndarray:
        return _rollout_frame(env, dt, camera, width, height, fast=fast, rays=rays, hud=hud)

    with VideoWriter(path, fps, quality) as video:
        video.append(frame())
        with substep_frames(physics, per_step, lambda _, dt: video.append(frame(dt))):
            while not timestep.last() and (max_steps is None or steps < max_steps):
                timestep = env.step(policy(timestep, physics))
                steps += 1
                if steps % frame_skip == 0 or timestep.last():
                    video.append(frame())
    diag = getattr(env.task, "diagnostics", None) or {}
    return {
        "frames": video.frames,
        "steps": steps,
        "distance": diag.get("distance"),
        "goal": diag.get("goal"),
        "collision": diag.get("collision"),
        "sim_time": float(diag.get("sim_time", steps * env.control_timestep())),
        "fps": fps,
        "wall_time": time.perf_counter() - t0,
        "path": str(path),
    }


def _rollout_rate(env, frame_skip: int, fps: float | None) -> tuple[int, float]:
    """``(frames per control step, video frames/s)`` of :func:`record_rollout`.

    Raises:
        ValueError: ``fps`` is not a valid rate, or is given with ``frame_skip`` > 1.
    """
    if fps is None:
        return 1, 1.0 / (env.control_timestep() * frame_skip)
    if frame_skip != 1:
        raise ValueError(
            f"give fps or frame_skip, not both (fps={fps!r}, frame_skip={frame_skip}): "
            "fps=None with frame_skip=k writes one frame every k control steps"
        )
    return frames_per_step(fps, env.control_timestep(), env.physics.timestep()), float(fps)


def _rollout_frame(
    env, dt: float, camera: str | int, width: int, height: int, *, fast: bool, rays: bool, hud: bool
) -> np.ndarray:
    """One frame of :func:`record_rollout`, ``dt`` sim seconds after the last control step."""
    diag = getattr(env.task, "diagnostics", None) or {}
    shown = {**diag, "sim_time": diag["sim_time"] + dt} if dt and "sim_time" in diag else diag
    return render_frame(
        env.physics,
        camera,
        width,
        height,
        fast=fast,
        rays=rays,
        text=hud_text(shown) if hud and diag else None,
        checkpoint=next_checkpoint_xy(env, diag) if rays else None,
        d_max=getattr(env.task, "d_max", None),
    )
