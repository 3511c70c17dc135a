"""The walls at their cost: the physics holds only the wall boxes near the car.

A shipped track's MJCF has every wall box (``wall_left_i`` / ``wall_right_i``: 1 532 on the
paper track) in its world body, and MuJoCo pays for each of them on every sub-step
(``mj_kinematics`` places every geom, the rangefinders test every geom, the collision's
midphase walks them). The car only ever meets the walls near it: a ray reads at most
``d_max`` (a farther hit or a miss reads ``d_max``, :meth:`mjdrive.rules.Rules.state`), and
a contact needs a wall within the car's own size. So the physics model built by
:func:`mjdrive.suite.wall_model.build` holds two small pools of box slots instead, and
:class:`WallPool` rewrites the slots' ``geom_pos`` / ``geom_quat`` / ``geom_size`` (and
their bounding volumes) from the full wall list as the car moves:

* *contact slots*, in the world body and colliding as the walls do: every wall within the
  car's reach (its farthest geom's bounding sphere) of the car's grid cell;
* *ray slots*, in a static body ``wall_rays`` whose geoms do not collide (contype and
  conaffinity 0: the collision's broadphase skips the body): every other wall within
  ``d_max`` plus the rangefinders' offset of the cell.

The pool follows the car on a grid of :data:`CELL` m cells, checked before every physics
step that runs collision or sensors (``mj_step``, ``mj_step1``, ``mj_forward``): the slots
then hold every wall a ray of the coming step can meet within ``d_max`` and every wall a
contact of that step can involve, with the same boxes at the same poses (copied from the
full model's compiled ``geom_pos`` / ``geom_quat`` / ``geom_size``). The same boxes at the
same poses give the same ray distances and the same contacts, so the readings are the full
model's (``tests/test_walls.py`` checks it against the full model, step by step, over laps
and crashes; the goldens pass unchanged). Free slots are parked 1 km below the floor, out
of every ray's and contact's reach.

The full model (every wall) is kept for drawing: :meth:`FullWalls.render_data` copies a
car's state into it (``Physics.render_model_data``, ``Physics.render``, the vector env's
frames), so frames show every wall.

The slot layout (the slots' names, :data:`CONTACT_PREFIX` / :data:`RAY_PREFIX`, and the
parked row) is shared with :mod:`mjdrive.suite.wall_model`, which builds the pooled model
(:func:`mjdrive.suite.wall_model.build`); this module holds what runs with it: the wall
table, the grid and the pool.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjdrive.suite import wall_clearance

#: Build the pooled model (``False``: every env gets the full model, every wall; what the
#: tests compare the pool against). Read when an env is made.
ENABLED = True
#: Edge of a grid cell (m): the pool is rewritten when the car enters a new cell.
CELL = 4.0
#: Where free slots wait (m): far below the floor, beyond every ray and contact.
PARK_Z = -1000.0
#: Name prefixes of the contact slots and of the ray slots of a pooled model.
CONTACT_PREFIX = "wall_contact_"
RAY_PREFIX = "wall_ray_"
#: Fields that must be the same for every wall for a slot to stand in for any of them.
SHARED_FIELDS = (
    "geom_type", "geom_contype", "geom_conaffinity", "geom_condim", "geom_priority",
    "geom_friction", "geom_solmix", "geom_solref", "geom_solimp", "geom_margin", "geom_gap",
    "geom_matid", "geom_rgba", "geom_group",
)  # fmt: skip


class FullWalls:
    """The wall list of one full model: each wall's compiled box, and their distances.

    Row ``n`` (one past the last wall) is a parked box, the filler of free slots.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, ids: np.ndarray):
        self.model = model  # the full model (kept for rendering)
        self.ids = ids
        n = self.n = len(ids)
        park = np.array([[0.0, 0.0, PARK_Z]])
        # The poses mj_kinematics gives the walls (world-body geoms: their own frames).
        self.xpos = np.vstack([data.geom_xpos[ids], park])
        self.xmat = np.vstack([data.geom_xmat[ids], np.eye(3).reshape(1, 9)])
        self.pos = np.vstack([model.geom_pos[ids], park])
        self.quat = np.vstack([model.geom_quat[ids], [[1.0, 0.0, 0.0, 0.0]]])
        self.size = np.vstack([model.geom_size[ids], [[0.01, 0.01, 0.01]]])
        self.aabb = np.vstack([model.geom_aabb[ids], [[0.0, 0.0, 0.0, 0.01, 0.01, 0.01]]])
        self.rbound = np.append(model.geom_rbound[ids], 0.02)
        # The footprint of each box: centre, heading and half extents in the plane.
        w, z = self.quat[:n, 0], self.quat[:n, 3]
        yaw = 2.0 * np.arctan2(z, w)
        self._xy = self.pos[:n, :2]
        self._cos, self._sin = np.cos(yaw), np.sin(yaw)
        self._half = self.size[:n, :2]
        self._data: mujoco.MjData | None = None
        self._others: np.ndarray | None = None  # the full model's geoms but the walls

    def distance(self, x: float, y: float) -> np.ndarray:
        """Distance (m) in the plane from ``(x, y)`` to each wall's footprint."""
        dx, dy = x - self._xy[:, 0], y - self._xy[:, 1]
        lx = np.abs(dx * self._cos + dy * self._sin) - self._half[:, 0]
        ly = np.abs(dy * self._cos - dx * self._sin) - self._half[:, 1]
        return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))

    def distance_rows(self, x: np.ndarray, y: np.ndarray, rows: np.ndarray) -> np.ndarray:
        """Distance (m) in the plane from each ``(x[k], y[k])`` to wall ``rows[k]``."""
        dx, dy = x - self._xy[rows, 0], y - self._xy[rows, 1]
        cs, sn, half = self._cos[rows], self._sin[rows], self._half[rows]
        lx = np.abs(dx * cs + dy * sn) - half[:, 0]
        ly = np.abs(dy * cs - dx * sn) - half[:, 1]
        return np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))

    def centre_lines(self, spacing: float) -> np.ndarray:
        """Points at most ``spacing`` m apart along each wall box's centre line."""
        n = self.n
        hl = self._half[:, 0]
        k = np.maximum(np.ceil(2 * hl / spacing).astype(int), 1)
        rows = np.repeat(np.arange(n), k + 1)
        t = np.concatenate([np.linspace(-1.0, 1.0, kk + 1) for kk in k]) * hl[rows]
        return self._xy[rows] + t[:, None] * np.stack([self._cos[rows], self._sin[rows]], 1)

    def render_data(
        self, model: mujoco.MjModel, data: mujoco.MjData
    ) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The full model and a data holding a pooled model's state, for drawing.

        Every wall, the car where ``data`` has it, the rangefinders' readings of ``data``;
        the visual fields of everything but the walls (the car's geoms, sites, materials,
        cameras, lights) are copied from ``model`` first, so that what a caller paints on
        its model shows. One data per full model: draw from one thread.
        """
        if self._data is None:
            self._data = mujoco.MjData(self.model)
        self.sync(model, data, self._data)
        return self.model, self._data

    def sync(self, model: mujoco.MjModel, data: mujoco.MjData, full_data: mujoco.MjData) -> None:
        """Puts a pooled model's state and visuals into ``full_data``, a data of the full
        model (see :meth:`render_data`)."""
        m = self.model
        if self._others is None:
            self._others = np.setdiff1d(np.arange(m.ngeom), self.ids)
        pooled = _non_slot_geoms(model)
        if len(pooled) != len(self._others):
            raise ValueError("the model is not a pooled model of these walls")
        for name in _GEOM_VISUALS:
            getattr(m, name)[self._others] = getattr(model, name)[pooled]
        for name in _OTHER_VISUALS:
            getattr(m, name)[:] = getattr(model, name)
        d = full_data
        d.qpos[:], d.qvel[:], d.ctrl[:] = data.qpos, data.qvel, data.ctrl
        d.time = data.time
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_camlight(m, d)
        d.sensordata[:] = data.sensordata


_GEOM_VISUALS = ("geom_rgba", "geom_matid", "geom_group", "geom_size", "geom_pos", "geom_quat")
_OTHER_VISUALS = (
    "mat_rgba", "site_rgba", "site_size", "site_group", "cam_pos", "cam_quat", "cam_fovy",
    "light_pos", "light_dir", "light_diffuse", "light_ambient", "light_specular", "light_active",
)  # fmt: skip


def _non_slot_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Ids of a pooled model's geoms that are not slots (in the full model's order)."""
    (c0, c1), (r0, r1) = slot_range(model, CONTACT_PREFIX), slot_range(model, RAY_PREFIX)
    ids = np.arange(model.ngeom)
    return ids[((ids < c0) | (ids >= c1)) & ((ids < r0) | (ids >= r1))]


class WallGrid:
    """What the pool of one track holds in each grid cell, and the slot counts.

    Args:
        walls: The full wall list.
        contact_reach: Distance (m) from the car's origin within which a wall may touch it.
        ray_reach: Distance (m) from the car's origin within which a ray may meet a wall
            that it reads (``d_max`` plus the rangefinders' offset).
        corridor: ``(M, 2)`` points where the car drives; the slot counts are the most any
            cell within ``corridor_halfwidth`` of them needs.
        corridor_halfwidth: Half width (m) of the corridor around ``corridor``.
        cell: Edge of a grid cell (m).

    A cell holds the walls whose footprint lies within the reach plus half the cell's
    diagonal of the cell's centre, so within the reach of every point of the cell.
    """

    def __init__(self, walls, contact_reach, ray_reach, corridor, corridor_halfwidth, cell=CELL):
        self.walls = walls
        c = self.cell = float(cell)
        self.contact_reach = float(contact_reach)
        self._clear: dict[tuple[int, int], int] = {}  # wall_clearance masks, by cell
        half_diag = c * math.sqrt(0.5)
        self.r_contact = float(contact_reach) + half_diag + 1e-3
        self.r_ray = float(ray_reach) + half_diag + 1e-3
        self._cache: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        # Every (cell, wall) pair within the ray radius, by rasterising each wall's box.
        n, r = walls.n, self.r_ray
        ext = np.abs(walls._cos[:, None] * walls._half[:, :1]) + np.abs(
            walls._sin[:, None] * walls._half[:, 1:]
        )
        ext = np.hstack([ext, np.abs(walls._sin[:, None] * walls._half[:, :1])
                         + np.abs(walls._cos[:, None] * walls._half[:, 1:])])  # fmt: skip
        lo = np.floor((walls._xy - ext - r) / c).astype(np.int64)
        hi = np.floor((walls._xy + ext + r) / c).astype(np.int64)
        nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
        counts = nx * ny
        rows = np.repeat(np.arange(n), counts)
        k = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
        ix = lo[rows, 0] + k % nx[rows]
        iy = lo[rows, 1] + k // nx[rows]
        d = walls.distance_rows((ix + 0.5) * c, (iy + 0.5) * c, rows)
        keep = d <= r
        ix, iy, rows, d = ix[keep], iy[keep], rows[keep], d[keep]
        key = _key(ix, iy)
        order = np.lexsort((rows, key))
        self._key, self._rows = key[order], rows[order]
        self._near = (d[order] <= self.r_contact).astype(np.int64)
        self._ukey, self._start = np.unique(self._key, return_index=True)
        self._end = np.append(self._start[1:], len(self._key))
        # The slot counts: the most any corridor cell needs.
        pts = np.asarray(corridor, dtype=float)
        steps = np.arange(-corridor_halfwidth, corridor_halfwidth + c, c)
        cells = np.unique(np.concatenate([
            _key(*np.floor((pts + (ox, oy)) / c).astype(np.int64).T)
            for ox in steps for oy in steps
        ]))  # fmt: skip
        where = np.searchsorted(self._ukey, cells)
        where = where[
            (where < len(self._ukey))
            & (self._ukey[np.minimum(where, len(self._ukey) - 1)] == cells)
        ]
        near = np.add.reduceat(self._near, self._start[where]) if len(where) else np.zeros(1)
        total = self._end[where] - self._start[where] if len(where) else np.zeros(1)
        self.n_contact = max(1, int(np.max(near)))
        self.n_ray = max(1, int(np.max(total - near)))
        self.overflows = 0  # cells that needed more slots than there are (see cell_pools)

    def _select(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Wall rows within the contact radius and the rest within the ray radius."""
        key = int(_key(np.int64(i), np.int64(j)))
        at = int(np.searchsorted(self._ukey, key))
        if at == len(self._ukey) or self._ukey[at] != key:
            return np.empty(0, np.intp), np.empty(0, np.intp)
        a, b = self._start[at], self._end[at]
        rows, near = self._rows[a:b], self._near[a:b].astype(bool)
        return rows[near], rows[~near]

    def cell_pools(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """Wall rows of the contact and the ray slots in cell ``(i, j)``, padded with the
        parked row to the slot counts (cached).

        A cell off the corridor that needs more slots than there are keeps the nearest
        walls that fit (counted in :attr:`overflows`; it cannot happen on the corridor,
        where the counts come from).
        """
        hit = self._cache.get((i, j))
        if hit is not None:
            return hit
        near, far = self._select(i, j)
        if len(near) > self.n_contact or len(far) > self.n_ray:
            self.overflows += 1
            c = self.cell
            d = self.walls.distance((i + 0.5) * c, (j + 0.5) * c)
            near = near[np.argsort(d[near], kind="stable")[: self.n_contact]]
            far = far[np.argsort(d[far], kind="stable")[: self.n_ray]]
        park = self.walls.n
        pools = (_pad(near, self.n_contact, park), _pad(far, self.n_ray, park))
        self._cache[(i, j)] = pools
        return pools

    def clear_mask(self, i: int, j: int) -> int:
        """Cell ``(i, j)``'s :func:`mjdrive.suite.wall_clearance.clear_mask` (cached)."""
        mask = self._clear.get((i, j))
        if mask is None:
            c = self.cell
            rows = self._select(i, j)[0]
            mask = wall_clearance.clear_mask(self.walls, rows, i * c, j * c, c, self.contact_reach)
            self._clear[(i, j)] = mask
        return mask


def _key(i, j):
    """One int64 per cell ``(i, j)`` (|i|, |j| < 2**31)."""
    return (np.asarray(i, np.int64) << 32) + (np.asarray(j, np.int64) + (1 << 31))


def _pad(rows: np.ndarray, n: int, fill: int) -> np.ndarray:
    out = np.full(n, fill, dtype=np.intp)
    out[: len(rows)] = np.sort(rows)
    return out


class WallPool:
    """The slots of one pooled model, kept on the walls around its car.

    Args:
        grid: The track's :class:`WallGrid`.
        model: A pooled model from :func:`mjdrive.suite.wall_model.build` (this pool writes
            its slots).
        data: The model's data (this pool writes the slots' poses, which MuJoCo computes
            only at ``mj_resetData``: the pooled model lets static bodies be, see
            :func:`mjdrive.suite.wall_model.build`).
        qpos_adr: ``qpos`` address of the car's free joint.
    """

    def __init__(self, grid: WallGrid, model: mujoco.MjModel, data: mujoco.MjData, qpos_adr: int):
        self.grid, self.model, self.data = grid, model, data
        self._adr = int(qpos_adr)
        c0, c1 = slot_range(model, CONTACT_PREFIX)
        r0, r1 = slot_range(model, RAY_PREFIX)
        if c1 - c0 != grid.n_contact or r1 - r0 != grid.n_ray:
            raise ValueError("the model's wall slots do not match the grid's slot counts")
        w, d = grid.walls, data
        # (wall table, view of the slots' rows) pairs: the views never move.
        self._writes = [
            [
                (w.xpos, d.geom_xpos[a:b]),
                (w.xmat, d.geom_xmat[a:b]),
                (w.pos, model.geom_pos[a:b]),
                (w.quat, model.geom_quat[a:b]),
                (w.size, model.geom_size[a:b]),
                (w.aabb, model.geom_aabb[a:b]),
                (w.rbound, model.geom_rbound[a:b]),
            ]
            for a, b in ((c0, c1), (r0, r1))
        ]
        self.cell: tuple[int, int] | None = None
        self._lo_x = self._hi_x = self._lo_y = self._hi_y = 0.0
        self._clear = 0  # the cell's wall_clearance mask
        self._per_m = wall_clearance.SUB / grid.cell  # sub-cells per metre
        self.rewrites = 0

    def follow(self, qpos) -> bool:
        """Puts the slots on the walls around the car at ``qpos`` (a no-op within the cell
        of the last call); whether a wall may touch the car there (``False``: no wall is
        within its reach, :mod:`mjdrive.suite.wall_clearance`)."""
        a = self._adr
        x, y = qpos[a : a + 2].tolist()
        if not (self._lo_x <= x < self._hi_x and self._lo_y <= y < self._hi_y):
            self.move(x, y)
            if not (self._lo_x <= x < self._hi_x and self._lo_y <= y < self._hi_y):
                return True  # not finite: the slots stay
        per_m = self._per_m
        k = int((x - self._lo_x) * per_m) + wall_clearance.STRIDE * int((y - self._lo_y) * per_m)
        return not (self._clear >> k) & 1

    def move(self, x: float, y: float) -> None:
        """Rewrites the slots for the cell of ``(x, y)``."""
        g = self.grid
        c = g.cell
        if not (math.isfinite(x) and math.isfinite(y)):
            return  # a diverged state: the task ends the episode; keep the slots
        i, j = math.floor(x / c), math.floor(y / c)
        self.cell = (i, j)
        self._clear = g.clear_mask(i, j)
        self._lo_x, self._hi_x = i * c, (i + 1) * c
        self._lo_y, self._hi_y = j * c, (j + 1) * c
        for rows, writes in zip(g.cell_pools(i, j), self._writes, strict=True):
            for table, view in writes:
                table.take(rows, axis=0, out=view)  # the method: np.take adds a Python call
        self.rewrites += 1


def slot_range(model: mujoco.MjModel, prefix: str) -> tuple[int, int]:
    """``(first, one past the last)`` id of the geoms named ``prefix*`` (contiguous)."""
    ids = [
        i
        for i in range(model.ngeom)
        if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith(prefix)
    ]
    if not ids or ids != list(range(ids[0], ids[0] + len(ids))):
        raise ValueError(f"the model has no contiguous {prefix}* slots")
    return ids[0], ids[-1] + 1


def wall_ids(model: mujoco.MjModel) -> np.ndarray:
    """Ids of the geoms named ``wall_*`` (the walls of a full model)."""
    return np.array(
        [
            i
            for i in range(model.ngeom)
            if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith("wall_")
        ],
        dtype=np.intp,
    )


def poolable(model: mujoco.MjModel, ids: np.ndarray) -> bool:
    """Whether the walls ``ids`` of ``model`` can be pooled: boxes of the world body that
    differ only in pose and size."""
    if len(ids) == 0 or (model.geom_bodyid[ids] != 0).any():
        return False
    for name in SHARED_FIELDS:
        values = getattr(model, name)[ids]
        if not (values == values[:1]).all():
            return False
    if int(model.geom_type[ids[0]]) != int(mujoco.mjtGeom.mjGEOM_BOX):
        return False
    # Upright boxes (turned about z only): the pool measures their footprints in the plane.
    return bool(np.all(np.abs(model.geom_quat[ids, 1:3]) < 1e-12))
