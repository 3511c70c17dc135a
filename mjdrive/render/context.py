"""The GL side of a frame: one cached ``mujoco.Renderer`` per model and size, frustum
culling, and :func:`render_frame`.

Frames come from :class:`mujoco.Renderer`, not from ``dm_control``'s ``physics.render``: it
is as fast or faster on llvmpipe, and it does not depend on which backend dm_control picked
when it was imported. The GL backend itself is settled by :mod:`mjdrive.gl` (see
``docs/RENDERING.md``) before :mod:`mjdrive.render` imports this module.
"""

from __future__ import annotations

import atexit
import collections
import importlib
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from mjdrive import gl
from mjdrive.render.overlay import draw_marker, draw_rays, model_data
from mjdrive.render.text import burn_text

__all__ = [
    "SCENE_OPTION",
    "close_renderers",
    "get_renderer",
    "offscreen_geoms",
    "render_frame",
    "update_scene",
]

_MAX_RENDERERS = 8
_FAST_OFF = (
    mujoco.mjtRndFlag.mjRND_SHADOW,
    mujoco.mjtRndFlag.mjRND_REFLECTION,
    mujoco.mjtRndFlag.mjRND_SKYBOX,
)

#: The visual options of every frame. MuJoCo's own rangefinder lines (yellow) are off:
#: ``rays=True`` draws the rays instead.
SCENE_OPTION = mujoco.MjvOption()
SCENE_OPTION.flags[mujoco.mjtVisFlag.mjVIS_RANGEFINDER] = False

# (id(model), width, height, fast) -> (model, Renderer); the model is kept so its id stays valid.
_renderers: collections.OrderedDict[tuple, tuple[Any, mujoco.Renderer]] = collections.OrderedDict()


# ---------------------------------------------------------------------- renderer cache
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


def get_renderer(model: mujoco.MjModel, width: int, height: int, fast: bool) -> mujoco.Renderer:
    """The cached renderer for this model, size and quality (created on first use).

    Args:
        model: the raw ``MjModel``.
        width: image width in pixels.
        height: image height in pixels.
        fast: the fast settings (see :func:`render_frame`), baked into the GL context.

    Returns:
        A ``mujoco.Renderer``; at most 8 are kept, the least recently used is closed.

    Raises:
        mjdrive.gl.GLBackendError: no usable OpenGL backend.
    """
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


def offscreen_geoms(model, data, cam: int, aspect: float) -> np.ndarray:
    """Ids of visible-group geoms whose bounding sphere lies outside a camera's frustum.

    MuJoCo issues one draw call per geom even when it is off screen, and a CPU rasteriser
    pays for each: on the 2 200-wall paper track that is most of a chase-camera frame
    (docs/RENDERING.md, "Fast mode"; docs/benchmarks/render_speed.txt). Culling them (only
    where no shadow or reflection could show them) is lossless.

    Args:
        model: the raw ``MjModel``.
        data: its ``MjData``, after ``forward`` (uses ``geom_xpos``, ``cam_xpos``/``xmat``).
        cam: camera id; -1 (free camera) and orthographic cameras cull nothing.
        aspect: image width / height.

    Returns:
        Geom ids, possibly empty.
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


def update_scene(renderer, model, data, camera: str | int, fast: bool) -> None:
    """``renderer.update_scene``; with ``fast``, geoms outside the camera frustum are left out.

    The culled geoms are moved to a hidden group (``geom_group``, a visual-only field) for
    the duration of ``mjv_updateScene`` and restored before returning; the image is the same.

    Args:
        renderer: a renderer from :func:`get_renderer`.
        model: the raw ``MjModel``.
        data: its ``MjData``.
        camera: camera name or id.
        fast: cull off-screen geoms.

    Raises:
        ValueError: an unknown camera name (the message lists the model's cameras).
    """
    cam = _camera_id(model, camera)
    hidden = offscreen_geoms(model, data, cam, renderer.width / renderer.height) if fast else ()
    if len(hidden) == 0:
        renderer.update_scene(data, cam, SCENE_OPTION)
        return
    groups = model.geom_group[hidden].copy()
    model.geom_group[hidden] = _HIDDEN_GROUP
    try:
        renderer.update_scene(data, cam, SCENE_OPTION)
    finally:
        model.geom_group[hidden] = groups


def close_renderers() -> None:
    """Free every cached renderer and its GL context (also run at interpreter exit)."""
    while _renderers:
        _, (_, renderer) = _renderers.popitem()
        renderer.close()


# Free GL contexts before interpreter teardown, while PyOpenGL can still run.
atexit.register(close_renderers)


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
    checkpoint: Sequence[float] | np.ndarray | None = None,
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
        fast: no shadows, reflections, skybox or multisampling (many times cheaper on a CPU
            rasteriser: docs/benchmarks/render_speed.txt); ``False`` renders the model's own
            visual settings.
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
    model, data = model_data(physics)
    renderer = get_renderer(model, int(width), int(height), bool(fast))
    update_scene(renderer, model, data, camera, fast)
    if rays:
        draw_rays(renderer.scene, (model, data), d_max, max(1.5, height / 160))
    if checkpoint is not None:
        draw_marker(renderer.scene, checkpoint, radius=0.4)
    frame = renderer.render()
    if text is not None:
        burn_text(frame, text)
    return frame
