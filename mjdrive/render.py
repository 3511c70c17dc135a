"""Offscreen frames and videos: cameras ``top``/``chase``, a range-ray overlay, a text HUD.

Frames come from :class:`mujoco.Renderer` (one per model, image size and quality, cached),
not from ``dm_control``'s ``physics.render``: it is as fast or faster on llvmpipe, and it does
not depend on which backend dm_control picked when it was imported. The GL backend itself is
settled by :mod:`mjdrive.gl` (see ``docs/RENDERING.md``).

``python -m mjdrive.render --demo`` writes the demo videos under ``docs/``.
"""

from __future__ import annotations

import argparse
import atexit
import collections
import functools
import importlib
import os
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive import gl

gl.settle_backend()  # no-op when mjdrive/__init__ already did it; must precede `import mujoco`

import imageio  # noqa: E402
import mujoco  # noqa: E402

__all__ = [
    "VideoWriter",
    "burn_text",
    "close_renderers",
    "record_rollout",
    "render_frame",
]

#: Number of rangefinder rays drawn by the overlay (sites ``range_0`` ... ``range_7``).
NUM_RAYS = 8
#: Ray length for misses and the colour scale when neither ``d_max`` nor a sensor cutoff is
#: given (the task's default d_max).
DEFAULT_D_MAX = 20.0
_MAX_RENDERERS = 8
_FAST_OFF = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)

# MuJoCo's own rangefinder visualisation (yellow lines) is off: ``rays=True`` replaces it.
_OPTION = mujoco.MjvOption()
_OPTION.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False

# (id(model), width, height, fast) -> (model, Renderer); the model is kept so its id stays valid.
_renderers: collections.OrderedDict[tuple, tuple[Any, mujoco.Renderer]] = collections.OrderedDict()


# ---------------------------------------------------------------------- renderer cache
def _mj_model_data(physics) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The raw MjModel/MjData of a dm_control Physics (or of a (model, data) pair)."""
    if isinstance(physics, tuple):
        return physics
    model, data = physics.model, physics.data
    return getattr(model, "ptr", model), getattr(data, "ptr", data)


def _use_settled_context_class(backend: str) -> None:
    """Make ``mujoco.Renderer`` create a context of the settled backend.

    MuJoCo picks its GL context class once, when it is imported. If ``mujoco`` was imported
    before :func:`mjdrive.gl.settle_backend` exported ``MUJOCO_GL`` (e.g.
    ``from dm_control import suite`` above ``import mjdrive``), it picked GLFW, which fails
    headless; switch it to the class of the settled backend.
    """
    from mujoco.rendering.classic import gl_context

    current = getattr(gl_context, "GLContext", None)
    wanted = f"mujoco.{backend}"
    if current is not None and current.__module__.startswith(wanted):
        return
    try:
        gl_context.GLContext = importlib.import_module(wanted).GLContext
    except ImportError as err:  # e.g. PYOPENGL_PLATFORM set to another platform
        raise gl.GLBackendError(f"cannot load MuJoCo's {backend} GL context: {err}") from err


def _renderer(model: mujoco.MjModel, width: int, height: int, fast: bool) -> mujoco.Renderer:
    """A cached renderer for this model, size and quality (created on first use)."""
    key = (id(model), width, height, fast)
    hit = _renderers.get(key)
    if hit is not None and hit[0] is model:
        _renderers.move_to_end(key)
        return hit[1]
    backend = gl.require_backend()
    _use_settled_context_class(backend)
    # Context-creation-time settings: framebuffer size and multisampling. Set them on the
    # model only while the context is made, then restore what the model had.
    # Fast: no multisampling, box faces as one quad each (``numquads``, default 4 x 4), and
    # finite planes as a 4 x 4 grid instead of one quad per ``size[2]`` metres (0.1 m makes
    # the floor tens of thousands of quads). All three are baked into the context's display
    # lists here, so they are set only while it is made; the image barely changes.
    vis = model.vis
    saved = (
        vis.global_.offwidth,
        vis.global_.offheight,
        vis.quality.offsamples,
        vis.quality.numquads,
    )
    planes = np.flatnonzero(
        (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE) & np.all(model.geom_size[:, :2] > 0, 1)
    )
    spacing = model.geom_size[planes, 2].copy()
    vis.global_.offwidth = max(saved[0], width)
    vis.global_.offheight = max(saved[1], height)
    if fast:
        vis.quality.offsamples = 0
        vis.quality.numquads = 1
        model.geom_size[planes, 2] = np.maximum(spacing, model.geom_size[planes, :2].max(1) / 2)
    try:
        renderer = mujoco.Renderer(model, height=height, width=width)
    except Exception as err:  # noqa: BLE001 - any context failure means "no usable backend"
        other = "osmesa" if backend == "egl" else "egl"
        raise gl.GLBackendError(
            f"could not create a {backend} OpenGL context ({type(err).__name__}: {err}). "
            f"Try MUJOCO_GL={other}; see docs/RENDERING.md."
        ) from err
    finally:
        vis.global_.offwidth, vis.global_.offheight = saved[:2]
        vis.quality.offsamples, vis.quality.numquads = saved[2:]
        model.geom_size[planes, 2] = spacing
    for flag in _FAST_OFF:
        renderer.scene.flags[flag] = not fast
    _renderers[key] = (model, renderer)
    while len(_renderers) > _MAX_RENDERERS:
        _, (_, old) = _renderers.popitem(last=False)
        old.close()
    return renderer


#: Group that hides culled geoms (MuJoCo's default ``mjvOption.geomgroup`` shows 0-2 only).
_HIDDEN_GROUP = 5


def _camera_id(model: mujoco.MjModel, camera: str | int) -> int:
    if isinstance(camera, str):
        cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam < 0:
            names = [
                mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)
            ]
            raise ValueError(f"unknown camera {camera!r}: the model has {names}")
        return cam
    return int(camera)


def _offscreen_geoms(model, data, cam: int, aspect: float) -> np.ndarray:
    """Ids of visible-group geoms whose bounding sphere lies outside a camera's frustum.

    MuJoCo issues one draw call per geom even when it is off screen, and a CPU rasteriser
    pays ~10 us for each: on the 2 200-wall paper track that is most of a chase-camera
    frame. Culling them (only where no shadow or reflection could show them) is lossless.
    """
    if cam < 0 or model.cam_projection[cam] != 0 or np.any(model.cam_sensorsize[cam] > 0):
        return np.empty(0, dtype=int)
    rbound = model.geom_rbound
    candidates = np.flatnonzero((rbound > 0) & (model.geom_group < 3))  # planes have rbound 0
    rel = data.geom_xpos[candidates] - data.cam_xpos[cam]
    local = rel @ data.cam_xmat[cam].reshape(3, 3)  # camera frame: x right, y up, looks -z
    depth = -local[:, 2]
    r = rbound[candidates]
    tan_y = np.tan(np.deg2rad(model.cam_fovy[cam]) / 2)
    tan_x = tan_y * aspect
    extent = model.stat.extent
    outside = (
        (depth + r < model.vis.map.znear * extent)
        | (depth - r > model.vis.map.zfar * extent)
        | ((np.abs(local[:, 0]) - depth * tan_x) > r * np.sqrt(1 + tan_x**2))
        | ((np.abs(local[:, 1]) - depth * tan_y) > r * np.sqrt(1 + tan_y**2))
    )
    return candidates[outside]


def _update_scene(renderer, model, data, camera: str | int, fast: bool) -> None:
    """``renderer.update_scene``; with ``fast``, geoms outside the camera frustum are left out.

    The culled geoms are moved to a hidden group (``geom_group``, a visual-only field) for
    the duration of ``mjv_updateScene`` and restored before returning; the image is the same.
    """
    cam = _camera_id(model, camera)
    hidden = _offscreen_geoms(model, data, cam, renderer.width / renderer.height) if fast else ()
    if len(hidden) == 0:
        renderer.update_scene(data, cam, _OPTION)
        return
    groups = model.geom_group[hidden].copy()
    model.geom_group[hidden] = _HIDDEN_GROUP
    try:
        renderer.update_scene(data, cam, _OPTION)
    finally:
        model.geom_group[hidden] = groups


def close_renderers() -> None:
    """Free every cached renderer and its GL context (also run at interpreter exit)."""
    while _renderers:
        _, (_, renderer) = _renderers.popitem()
        renderer.close()


# Free GL contexts before interpreter teardown, while PyOpenGL can still run.
atexit.register(close_renderers)


# ---------------------------------------------------------------------- overlay
@functools.lru_cache(maxsize=32)
def _ray_layout(model_id: int, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(site ids, sensordata addresses, cutoffs) of the rangefinders on ``range_0..7``."""
    del model_id  # part of the cache key only
    sites, adrs, cutoffs = [], [], []
    for i in range(NUM_RAYS):
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"range_{i}")
        if site < 0:
            raise ValueError(f"rays=True needs site 'range_{i}' in the model")
        match = np.flatnonzero(
            (model.sensor_type == mujoco.mjtSensor.mjSENS_RANGEFINDER)
            & (model.sensor_objtype == mujoco.mjtObj.mjOBJ_SITE)
            & (model.sensor_objid == site)
        )
        if match.size == 0:
            raise ValueError(f"rays=True needs a rangefinder sensor on site 'range_{i}'")
        sites.append(site)
        adrs.append(model.sensor_adr[match[0]])
        cutoffs.append(model.sensor_cutoff[match[0]])
    return np.array(sites), np.array(adrs), np.array(cutoffs, dtype=float)


def ray_segments(physics, d_max: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The eight range rays as world-frame segments.

    Args:
        physics: a dm_control Physics (or a ``(MjModel, MjData)`` pair) after ``forward``.
        d_max: range cutoff used for misses (a reading of -1) and for the colour scale;
            defaults to each sensor's ``cutoff`` (:data:`DEFAULT_D_MAX` where it has none).

    Returns:
        ``(starts, ends, fraction)``: ``(8, 3)``, ``(8, 3)`` and ``(8,)`` distance / d_max.
    """
    model, data = _mj_model_data(physics)
    sites, adrs, cutoffs = _ray_layout(id(model), model)
    if d_max is not None:
        reach = np.full(NUM_RAYS, float(d_max))
    else:
        reach = np.where(cutoffs > 0, cutoffs, DEFAULT_D_MAX)
    dist = np.asarray(data.sensordata[adrs], dtype=float)
    dist = np.where(dist < 0, reach, np.minimum(dist, reach))
    starts = data.site_xpos[sites].copy()
    axes = data.site_xmat[sites].reshape(-1, 3, 3)[:, :, 2]  # each site's +Z axis
    ends = starts + axes * dist[:, None]
    return starts, ends, dist / reach


def _add_geom(scene: mujoco.MjvScene) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    scene.ngeom += 1
    return geom


def _draw_rays(scene, physics, d_max, line_px: float) -> None:
    starts, ends, frac = ray_segments(physics, d_max)
    for a, b, f in zip(starts, ends, frac, strict=True):
        geom = _add_geom(scene)
        if geom is None:
            return
        rgba = np.array([1.0 - f, f, 0.0, 1.0], dtype=np.float32)  # red near -> green far
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, line_px, a, b)


def _draw_marker(scene, xy: Sequence[float], radius: float) -> None:
    geom = _add_geom(scene)
    if geom is None:
        return
    pos = np.array([float(xy[0]), float(xy[1]), radius], dtype=float)
    mujoco.mjv_initGeom(
        geom,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, radius, radius]),
        pos,
        np.eye(3).ravel(),
        np.array([1.0, 0.85, 0.0, 0.8], dtype=np.float32),
    )


# ---------------------------------------------------------------------- text HUD
@functools.lru_cache(maxsize=4)
def _font(px: int):
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    font = FT2Font(font_manager.findfont(font_manager.FontProperties(family="DejaVu Sans Mono")))
    font.set_size(px, 72)
    return font


@functools.lru_cache(maxsize=512)
def _line_mask(line: str, px: int) -> np.ndarray:
    """Antialiased coverage (H, W) float32 in [0, 1] of one line of text."""
    from matplotlib.ft2font import LoadFlags

    font = _font(px)
    font.set_text(line, 0.0, flags=LoadFlags.FORCE_AUTOHINT)
    font.draw_glyphs_to_bitmap(antialiased=True)
    return np.asarray(font.get_image(), dtype=np.float32) / 255.0


def _text_lines(text: str | Mapping[str, Any] | Sequence[str]) -> list[str]:
    if isinstance(text, str):
        return text.splitlines() or [""]
    if isinstance(text, Mapping):
        lines = []
        for key, value in text.items():
            if isinstance(value, float | np.floating):
                value = f"{value:.1f}"
            lines.append(f"{key}: {value}")
        return lines
    return [str(line) for line in text]


def burn_text(
    frame: np.ndarray,
    text: str | Mapping[str, Any] | Sequence[str],
    *,
    px: int | None = None,
    origin: tuple[int, int] = (4, 4),
    color: tuple[int, int, int] = (255, 255, 255),
) -> np.ndarray:
    """Draw text onto a frame in place, white on a translucent dark box.

    Args:
        frame: ``(H, W, 3)`` uint8 image, modified in place.
        text: a string (newlines split lines), a ``{label: value}`` dict (floats printed
            with one decimal) or a list of lines.
        px: font size in pixels; defaults to ``H / 24`` (10 px at 240 rows).
        origin: top-left corner ``(x, y)`` of the text box.
        color: text colour.

    Returns:
        The same ``frame``.
    """
    h, w = frame.shape[:2]
    px = px or max(8, round(h / 24))
    masks = [_line_mask(line, px) for line in _text_lines(text)]
    if not masks:
        return frame
    pad = max(2, px // 4)
    line_h = max(m.shape[0] for m in masks)
    box_w = max(m.shape[1] for m in masks) + 2 * pad
    box_h = line_h * len(masks) + 2 * pad
    x0, y0 = origin
    x1, y1 = min(w, x0 + box_w), min(h, y0 + box_h)
    if x1 <= x0 or y1 <= y0:
        return frame
    region = frame[y0:y1, x0:x1].astype(np.float32) * 0.45  # darken the box
    ink = np.asarray(color, dtype=np.float32)
    for i, mask in enumerate(masks):
        top = pad + i * line_h
        mh = min(mask.shape[0], region.shape[0] - top)
        mw = min(mask.shape[1], region.shape[1] - pad)
        if mh <= 0 or mw <= 0:
            continue
        a = mask[:mh, :mw, None]
        sub = region[top : top + mh, pad : pad + mw]
        sub[:] = sub * (1.0 - a) + ink * a
    frame[y0:y1, x0:x1] = region.astype(np.uint8)
    return frame


# ---------------------------------------------------------------------- frames
def render_frame(
    physics,
    camera: str | int = "chase",
    width: int = 320,
    height: int = 240,
    fast: bool = True,
    rays: bool = False,
    text: str | Mapping[str, Any] | Sequence[str] | None = None,
    *,
    checkpoint: Sequence[float] | None = None,
    d_max: float | None = None,
) -> np.ndarray:
    """Render one RGB frame offscreen.

    Args:
        physics: a dm_control ``mujoco.Physics`` (anything with ``.model.ptr``/``.data.ptr``),
            or a raw ``(MjModel, MjData)`` pair; rendered as it is (call ``forward`` first
            if you changed ``qpos`` yourself).
        camera: camera name (``"top"``: the whole map; ``"chase"``: follows the car) or id
            (-1: MuJoCo's free camera).
        width: image width in pixels.
        height: image height in pixels.
        fast: no shadows, reflections, skybox or multisampling (about 8x cheaper on a CPU
            rasteriser); ``False`` renders the model's own visual settings.
        rays: draw the eight rangefinder rays from sites ``range_i`` along their +Z axis for
            the measured distance (a miss, -1, is drawn to ``d_max``), red (near) to green
            (far).
        text: optional HUD text (string, ``{label: value}`` dict, or lines) burnt top-left.
        checkpoint: optional ``(x, y)`` of the next checkpoint, drawn as a yellow ball.
        d_max: range cutoff for the ray overlay; defaults to the sensors' ``cutoff``.

    Returns:
        ``(height, width, 3)`` uint8 array.

    Raises:
        mjdrive.gl.GLBackendError: no usable OpenGL backend (see ``docs/RENDERING.md``).
    """
    model, data = _mj_model_data(physics)
    renderer = _renderer(model, int(width), int(height), bool(fast))
    _update_scene(renderer, model, data, camera, fast)
    if rays:
        _draw_rays(renderer.scene, (model, data), d_max, max(1.5, height / 160))
    if checkpoint is not None:
        _draw_marker(renderer.scene, checkpoint, radius=0.4)
    frame = renderer.render()
    if text is not None:
        burn_text(frame, text)
    return frame


# ---------------------------------------------------------------------- video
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
        self._writer = None
        self._gif_frames: list[np.ndarray] | None = None

    def __enter__(self) -> VideoWriter:
        self.open()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def open(self) -> None:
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
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._gif_frames is not None:
            frames, self._gif_frames = self._gif_frames, None
            if frames:
                import imageio.v3 as iio

                iio.imwrite(self.path, np.stack(frames), duration=1000.0 / self.fps, loop=0)


def _hud(diag: Mapping[str, Any]) -> dict[str, str]:
    hud = {}
    if "distance" in diag:
        hud["distance"] = f"{diag['distance']:7.1f} m"
    if "speed" in diag:
        hud["speed"] = f"{diag['speed']:5.1f} m/s"
    if "sim_time" in diag:
        t = float(diag["sim_time"])
        hud["time"] = f"{int(t // 60):d}:{t % 60:04.1f}"
    return hud


def _next_checkpoint_xy(env, diag: Mapping[str, Any]):
    track = getattr(env.task, "track", None)
    if track is None or "checkpoint" not in diag:
        return None
    points = track.checkpoints
    return points[int(diag["checkpoint"]) % len(points)]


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

    def frame():
        diag = getattr(env.task, "diagnostics", None) or {}
        return render_frame(
            physics,
            camera,
            width,
            height,
            fast=fast,
            rays=rays,
            text=_hud(diag) if hud and diag else None,
            checkpoint=_next_checkpoint_xy(env, diag) if rays else None,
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


# ---------------------------------------------------------------------- demo CLI
def demo(out_dir: str | os.PathLike = "docs", quick: bool = False) -> list[dict[str, Any]]:
    """Write the README demo clips: a pure-pursuit lap of ``oval`` and a clip of ``paper``.

    Args:
        out_dir: folder for ``lap_oval.mp4`` and ``clip_paper.mp4``.
        quick: a few seconds each (for smoke tests).

    Returns:
        The :func:`record_rollout` summaries.
    """
    import mjdrive
    from mjdrive.controllers import PurePursuitController

    out = Path(out_dir)
    summaries = []
    clips = [
        # (track, file, camera, size, frame_skip, seconds of sim time; None: the episode)
        ("oval", "lap_oval.mp4", "chase", (480, 360), 1, None),
        ("paper", "clip_paper.mp4", "chase", (480, 360), 1, 60.0),
    ]
    for track_name, name, camera, (w, h), skip, seconds in clips:
        env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": track_name})
        track = env.task.track
        controller = PurePursuitController(track)
        controller.reset()
        limit = seconds if seconds is not None else float("inf")
        if quick:
            limit = 5.0
        max_steps = None if limit == float("inf") else int(limit / env.control_timestep())
        summary = record_rollout(
            env,
            lambda ts, physics, c=controller: c.act(physics),
            out / name,
            camera=camera,
            width=w,
            height=h,
            frame_skip=skip,
            max_steps=max_steps,
            quality=4,
        )
        summary["track"] = track_name
        summary["bytes"] = (out / name).stat().st_size
        print(
            f"{out / name}: {summary['frames']} frames, {summary['bytes'] / 1e6:.2f} MB, "
            f"distance {summary['distance']}, goal {summary['goal']}, "
            f"sim {summary['sim_time']:.1f} s, wall {summary['wall_time']:.1f} s"
        )
        summaries.append(summary)
    return summaries


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m mjdrive.render", description=__doc__)
    parser.add_argument("--demo", action="store_true", help="write the demo videos")
    parser.add_argument("--out", default="docs", help="output folder for --demo")
    parser.add_argument("--quick", action="store_true", help="5 s clips (smoke test)")
    args = parser.parse_args(argv)
    if not args.demo:
        parser.print_help()
        sys.exit(2)
    demo(args.out, quick=args.quick)


if __name__ == "__main__":
    main()
