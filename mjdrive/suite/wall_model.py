"""The pooled physics model of a track: its MJCF with the wall boxes replaced by slots.

:func:`build` compiles it once per track (cached); :mod:`mjdrive.suite.walls` holds the wall
table, the grid and the :class:`~mjdrive.suite.walls.WallPool` that keep the slots on the
walls around the car at run time.

MuJoCo's collision midphase walks a body's bounding-volume tree, which the compiler builds
once from the geoms' poses; the world body's tree would go stale as the contact slots move,
so the pooled model turns the midphase off (``mjDSBL_MIDPHASE``). With a handful of contact
slots the all-pairs test it falls back to is cheaper, and MuJoCo sorts a midphase's contacts
into the all-pairs order; the slots hold their walls in the full model's order, so the
contacts come out in the full model's order too. The pooled model also turns sleep on
(``mjENBL_SLEEP``; the car, being actuated, never sleeps): ``mj_kinematics`` then leaves the
geoms of static bodies alone, and the pool writes its slots' ``geom_xpos`` / ``geom_xmat``
itself (MuJoCo sets them from the model at ``mj_resetData``, which the model's rewritten
``geom_pos`` / ``geom_quat`` keep right).
"""

from __future__ import annotations

import copy
import functools
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from mjdrive.suite import walls

_MIDPHASE_BIT = int(mujoco.mjtDisableBit.mjDSBL_MIDPHASE)
_SLEEP_BIT = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
_NEVER_SLEEPS = (
    int(mujoco.mjtSleepPolicy.mjSLEEP_NEVER),
    int(mujoco.mjtSleepPolicy.mjSLEEP_AUTO_NEVER),
)


@functools.lru_cache(maxsize=16)
def build(xml: str, assets_key: tuple, d_max: float, width: float, cell: float = walls.CELL):
    """The pooled model of the track MJCF ``xml`` (cached): ``(model, grid)``, or
    ``(None, None)`` when its walls cannot be pooled (the caller then uses the full model).

    Args:
        xml: The track's MJCF (as :func:`mjdrive.scene.get_model_and_assets` returns it).
        assets_key: Its assets as a tuple of ``(name, bytes)`` pairs (hashable).
        d_max: The rangefinders' cutoff (m): walls farther than this are never read.
        width: The corridor's width (m): the slot counts are the most that any cell within
            half of it (and a metre) of a wall needs.
        cell: Grid cell edge (m).

    The returned model is shared: copy it (``copy.copy``) before stepping it.
    """
    assets = dict(assets_key)
    full = mujoco.MjModel.from_xml_string(xml, assets)
    ids = walls.wall_ids(full)
    if not walls.poolable(full, ids):
        return None, None
    full_data = mujoco.MjData(full)
    mujoco.mj_forward(full, full_data)
    table = walls.FullWalls(full, full_data, ids)
    car = full.body("car").id
    car_geoms = np.flatnonzero(full.body_rootid[full.geom_bodyid] == car)
    origin = full_data.xpos[car]
    contact_reach = float(
        np.max(np.linalg.norm(full_data.geom_xpos[car_geoms] - origin, axis=1)
               + full.geom_rbound[car_geoms] + full.geom_margin[car_geoms])
        + full.geom_margin[ids[0]]
    )  # fmt: skip
    sites = [i for i in range(full.nsite) if full.site_bodyid[i] == car]
    ray_reach = float(d_max) + float(
        max(np.linalg.norm(full_data.site_xpos[sites] - origin, axis=1), default=0.0)
    )
    # Where the car can be: within half the width of a wall (points every metre along each).
    grid = walls.WallGrid(
        table, contact_reach, ray_reach, table.centre_lines(1.0), width / 2 + 1.0, cell
    )
    model = _pooled_model(xml, assets, full, ids, grid)
    if model is None:
        return None, None
    slots = _slot_ids(model, walls.CONTACT_PREFIX)
    for name in walls.SHARED_FIELDS:  # a contact slot must collide and look as a wall does
        if not (getattr(model, name)[slots] == getattr(full, name)[ids[:1]]).all():
            return None, None
    return model, grid


def _pooled_model(xml, assets, full, ids, grid) -> mujoco.MjModel | None:
    """The MJCF with the walls replaced by the slots, compiled (``None`` if the car's tree
    may sleep)."""
    root = ET.fromstring(xml)
    world = root.find("worldbody")
    if world is None:
        raise ValueError("the track MJCF has no <worldbody>")
    template = None
    for geom in list(world.findall("geom")):
        if (geom.get("name") or "").startswith("wall_"):
            template = template if template is not None else dict(geom.attrib)
            world.remove(geom)
    assert template is not None
    for key in ("name", "pos", "size", "euler", "quat", "axisangle", "xyaxes", "zaxis"):
        template.pop(key, None)
    # A yawed initial pose: a slot must never be compiled as "same frame as its body",
    # or MuJoCo would ignore the geom_quat written into it.
    pose = {"pos": f"0 0 {walls.PARK_Z}", "size": "0.01 0.01 0.01", "euler": "0 0 30"}
    for k in range(grid.n_contact):
        world.append(ET.Element("geom", {**template, "name": f"{walls.CONTACT_PREFIX}{k}", **pose}))
    body = ET.SubElement(world, "body", {"name": "wall_rays"})
    quiet = {"contype": "0", "conaffinity": "0", "mass": "0"}
    for k in range(grid.n_ray):
        name = f"{walls.RAY_PREFIX}{k}"
        body.append(ET.Element("geom", {**template, "name": name, **pose, **quiet}))
    model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"), assets)
    model.opt.disableflags |= _MIDPHASE_BIT
    # Sleep on: mj_kinematics then skips the geoms of static bodies (the floor and the
    # slots, whose poses WallPool writes); the car's tree never sleeps (it is actuated:
    # MuJoCo's automatic policy), so its dynamics are the full model's.
    model.opt.enableflags |= _SLEEP_BIT
    car_tree = model.body_treeid[model.body("car").id]
    if model.tree_sleep_policy[car_tree] not in _NEVER_SLEEPS:
        return None  # a car that may sleep would stop; the caller uses the full model
    model.geom_sameframe[model.geom_bodyid == model.body("wall_rays").id] = 0
    model.geom_sameframe[_slot_ids(model, walls.CONTACT_PREFIX)] = 0
    # The visual scale of the full map, not of the few slots.
    model.stat.extent, model.stat.center[:] = full.stat.extent, full.stat.center
    return model


def _slot_ids(model, prefix):
    a, b = walls.slot_range(model, prefix)
    return np.arange(a, b)


def new_model(shared: mujoco.MjModel) -> mujoco.MjModel:
    """A copy of a pooled model that one car may write."""
    return copy.copy(shared)
