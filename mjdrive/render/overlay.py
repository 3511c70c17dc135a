"""What is drawn over the scene: the eight range rays, the next-checkpoint ball, the HUD text.

The rays and the ball are MuJoCo geoms added to a scene after ``update_scene`` (so they are
lit and depth-tested like the rest); the HUD is a ``{label: value}`` dict that
:func:`mjdrive.render.text.burn_text` writes onto the finished frame.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping, Sequence
from typing import Any

import mujoco
import numpy as np

from mjdrive.car import D_MAX, N_RAYS

__all__ = [
    "draw_marker",
    "draw_rays",
    "hud_text",
    "model_data",
    "next_checkpoint_xy",
    "ray_segments",
]


def model_data(physics) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The raw ``(MjModel, MjData)`` of a dm_control Physics, or the pair itself.

    A physics with ``render_model_data()`` (``mjdrive.suite.physics.Physics``) gives that:
    the full model, every wall, when its own model holds only the walls near the car.

    Args:
        physics: a dm_control ``Physics`` (``.model.ptr``/``.data.ptr``) or a
            ``(MjModel, MjData)`` pair.

    Returns:
        ``(MjModel, MjData)``.
    """
    if isinstance(physics, tuple):
        return physics
    full = getattr(physics, "render_model_data", None)
    if full is not None:  # mjdrive.suite.physics.Physics: every wall, also when pooled
        return full()
    model, data = physics.model, physics.data
    return getattr(model, "ptr", model), getattr(data, "ptr", data)


@functools.lru_cache(maxsize=32)
def _ray_layout(model_id: int, model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(site ids, sensordata addresses, cutoffs) of the rangefinders on ``range_0..7``."""
    del model_id  # part of the cache key only
    sites, adrs, cutoffs = [], [], []
    for i in range(N_RAYS):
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
            defaults to each sensor's ``cutoff`` (:data:`mjdrive.car.D_MAX` where it has none).

    Returns:
        ``(starts, ends, fraction)``: ``(8, 3)``, ``(8, 3)`` and ``(8,)`` distance / d_max.
    """
    model, data = model_data(physics)
    sites, adrs, cutoffs = _ray_layout(id(model), model)
    if d_max is not None:
        reach = np.full(N_RAYS, float(d_max))
    else:
        reach = np.where(cutoffs > 0, cutoffs, D_MAX)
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


def draw_rays(scene: mujoco.MjvScene, physics, d_max: float | None, line_px: float) -> None:
    """Add the eight rays to ``scene`` as lines, red (near) to green (far).

    Args:
        scene: the renderer's scene, after ``update_scene``.
        physics: a dm_control Physics or a ``(MjModel, MjData)`` pair.
        d_max: range cutoff (see :func:`ray_segments`).
        line_px: line width in pixels.
    """
    starts, ends, frac = ray_segments(physics, d_max)
    for a, b, f in zip(starts, ends, frac, strict=True):
        geom = _add_geom(scene)
        if geom is None:
            return
        rgba = np.array([1.0 - f, f, 0.0, 1.0], dtype=np.float32)
        mujoco.mjv_initGeom(
            geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3), np.eye(3).ravel(), rgba
        )
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, line_px, a, b)


def draw_marker(scene: mujoco.MjvScene, xy: Sequence[float] | np.ndarray, radius: float) -> None:
    """Add a translucent yellow ball resting on the ground at ``xy``.

    Args:
        scene: the renderer's scene, after ``update_scene``.
        xy: ``(x, y)`` in the map frame.
        radius: ball radius (m).
    """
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


def hud_text(diag: Mapping[str, Any]) -> dict[str, str]:
    """The rollout HUD: distance, speed and sim time from a task's ``diagnostics``.

    Args:
        diag: ``env.task.diagnostics`` (keys it lacks are left out).

    Returns:
        ``{"distance": "  123.4 m", "speed": "  9.9 m/s", "time": "1:02.3"}``.
    """
    hud = {}
    if "distance" in diag:
        hud["distance"] = f"{diag['distance']:7.1f} m"
    if "speed" in diag:
        hud["speed"] = f"{diag['speed']:5.1f} m/s"
    if "sim_time" in diag:
        t = float(diag["sim_time"])
        hud["time"] = f"{int(t // 60):d}:{t % 60:04.1f}"
    return hud


def next_checkpoint_xy(env, diag: Mapping[str, Any]) -> np.ndarray | None:
    """``(x, y)`` of the checkpoint the car drives to, or ``None`` if the task has no track.

    Args:
        env: a dm_control Environment (or anything with ``.task``) of the ``track`` domain.
        diag: ``env.task.diagnostics`` (its ``checkpoint`` index).

    Returns:
        The checkpoint's ``(x, y)``, or ``None``.
    """
    track = getattr(env.task, "track", None)
    if track is None or "checkpoint" not in diag:
        return None
    points = track.checkpoints
    return points[int(diag["checkpoint"]) % len(points)]
