"""Videos: an H.264/GIF writer and whole recorded rollouts."""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import imageio
import numpy as np

from mjdrive.render.context import render_frame
from mjdrive.render.overlay import hud_text, next_checkpoint_xy

__all__ = ["VideoWriter", "record_rollout"]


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
        fast: fast rendering settings (see :func:`render_frame`).
        rays: draw the range rays and the next checkpoint.
        hud: burn distance, speed and sim time (from ``env.task.diagnostics``) into frames.
        quality: video quality 0-10.

    Returns:
        ``{"frames", "steps", "distance", "goal", "collision", "sim_time", "fps",
        "wall_time", "path"}``; ``distance``/``goal``/``collision`` come from the task's
        diagnostics (``None`` if it has none).
    """
    frame_skip = max(1, int(frame_skip))
    fps = 1.0 / (env.control_timestep() * frame_skip)
    physics = env.physics
    t0 = time.perf_counter()
    timestep = env.reset()
    steps = 0

    def frame() -> np.ndarray:
        diag = getattr(env.task, "diagnostics", None) or {}
        return render_frame(
            physics,
            camera,
            width,
            height,
            fast=fast,
            rays=rays,
            text=hud_text(diag) if hud and diag else None,
            checkpoint=next_checkpoint_xy(env, diag) if rays else None,
            d_max=getattr(env.task, "d_max", None),
        )

    with VideoWriter(path, fps, quality) as video:
        video.append(frame())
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
