"""Offscreen frames and videos: cameras ``top``/``chase``, a range-ray overlay, a text HUD.

- :mod:`~mjdrive.render.context`: the cached ``mujoco.Renderer`` per model and size, frustum
  culling, :func:`render_frame`.
- :mod:`~mjdrive.render.overlay`: the rays, the next-checkpoint ball, the HUD fields.
- :mod:`~mjdrive.render.text`: text rasterised into frames (:func:`burn_text`).
- :mod:`~mjdrive.render.video`: :class:`VideoWriter`, frames at physics sub-steps,
  :func:`record_rollout`.

Importing works without any OpenGL library; only the first frame then raises
:class:`mjdrive.gl.GLBackendError` (see ``docs/RENDERING.md``). ``scripts/render_demo.py``
writes the demo videos under ``docs/``.
"""

from __future__ import annotations

from mjdrive import gl

gl.settle_backend()  # no-op when mjdrive/__init__ already did it; must precede `import mujoco`

from mjdrive.render.context import close_renderers, render_frame  # noqa: E402
from mjdrive.render.overlay import hud_text, next_checkpoint_xy, ray_segments  # noqa: E402
from mjdrive.render.text import burn_text  # noqa: E402
from mjdrive.render.video import (  # noqa: E402
    VideoWriter,
    frames_per_step,
    record_rollout,
    substep_frames,
    valid_fps,
)

__all__ = [
    "VideoWriter",
    "burn_text",
    "close_renderers",
    "frames_per_step",
    "hud_text",
    "next_checkpoint_xy",
    "ray_segments",
    "record_rollout",
    "render_frame",
    "substep_frames",
    "valid_fps",
]
