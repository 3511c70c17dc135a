"""The ``track`` domain's physics: named accessors for the car, and a control step that
checks for wall contact after every physics sub-step but reads the rangefinders once.

:func:`read_layout` (the model's names) and :func:`control_step` (the call sequence of one
control step) are shared with ``mjdrive.vector.batch_physics``, which steps N cars.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import operator

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco

from mjdrive import scene
from mjdrive.car import N_RAYS, wheel_targets
from mjdrive.suite import wall_model
from mjdrive.suite import walls as wall_pool

_SENSOR_BIT = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


@dataclasses.dataclass(frozen=True)
class Layout:
    """Where the car is in a ``track`` model: ids, addresses and sizes, read once by name.

    ``walls`` is a set, not a mask: a contact list holds a few geom ids, and a set lookup of
    those costs less than a numpy mask lookup (run on every sub-step).
    """

    walls: frozenset[int]  # the geoms named wall_*
    range_adr: np.ndarray  # sensordata address of range_0 .. range_7
    car_body: int
    wheel_geoms: np.ndarray  # wheel_left, wheel_right
    motors: np.ndarray  # motor_left, motor_right
    top_wheel_speed: float  # the servos' control range (rad/s)
    wheel_radius: float
    half_track: float  # half the distance between the wheels
    qpos_adr: int  # the free joint car_root
    qvel_adr: int


def read_layout(model: mujoco.MjModel) -> Layout:
    """The :class:`Layout` of ``model`` (both the single and the vector physics read it)."""
    left, right = model.body("wheel_left").id, model.body("wheel_right").id
    return Layout(
        walls=frozenset(
            i
            for i in range(model.ngeom)
            if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith("wall_")
        ),
        range_adr=np.array(
            [model.sensor_adr[model.sensor(f"range_{i}").id] for i in range(N_RAYS)]
        ),
        car_body=model.body("car").id,
        wheel_geoms=np.array([model.geom("wheel_left").id, model.geom("wheel_right").id]),
        motors=np.array([model.actuator("motor_left").id, model.actuator("motor_right").id]),
        top_wheel_speed=float(model.actuator_ctrlrange[model.actuator("motor_left").id, 1]),
        wheel_radius=float(model.geom_size[model.geom("wheel_left").id, 0]),
        half_track=0.5 * abs(float(model.body_pos[left, 1] - model.body_pos[right, 1])),
        qpos_adr=int(model.jnt_qposadr[model.joint("car_root").id]),
        qvel_adr=int(model.jnt_dofadr[model.joint("car_root").id]),
    )


def control_step(model, data, opt, n_sub: int, walls: frozenset[int], pool=None) -> bool:
    """One control step of ``n_sub`` physics steps, sensors evaluated after the last only;
    whether any contact of any sub-step touched a wall.

    ``mj_step2``, ``n_sub - 1`` times ``mj_step`` with a wall check after each, then
    ``mj_step1`` with the sensors on, so the rangefinders (about half the physics time) run
    once, on the new state. Wall contact is checked after *every* sub-step: a car that hits a
    wall at speed can bounce clear within one control step, and a check at its end alone
    would miss the crash. ``opt`` is ``model.opt`` (passed, as callers keep it at hand).

    ``pool``: the :class:`mjdrive.suite.walls.WallPool` of a pooled model, moved to the car
    before each call that runs collision or sensors (``mj_step``, ``mj_step1``), on the
    state that call reads; where it says no wall is within the car's reach of that state
    (:mod:`mjdrive.suite.wall_clearance`), that call's contacts are not read: none of them
    can be a wall's.
    """
    hit = False
    qpos = data.qpos
    near = True  # whether a wall may touch the car where the coming collision runs
    opt.disableflags |= _SENSOR_BIT
    try:
        mujoco.mj_step2(model, data)
        for _ in range(n_sub - 1):
            if pool is not None:
                near = pool.follow(qpos)
            mujoco.mj_step(model, data)  # collision runs on each sub-step's state
            if near and not hit and data.ncon:
                hit = not walls.isdisjoint(data.contact.geom.flat)
    finally:
        opt.disableflags &= ~_SENSOR_BIT
    if pool is not None:
        near = pool.follow(qpos)
    mujoco.mj_step1(model, data)
    if near and not hit and data.ncon:
        hit = not walls.isdisjoint(data.contact.geom.flat)
    return hit


class Physics(dm_mujoco.Physics):
    """Physics with named accessors for the car; rangefinders run once per control step.

    Built by :meth:`for_track`, the model holds a pool of wall slots that follows the car
    (:mod:`mjdrive.suite.walls`; the readings are those of every wall) and
    :meth:`render_model_data` gives the full model for frames.
    """

    @classmethod
    def for_track(cls, xml: str, assets: dict, d_max: float, width: float, pooled: bool = True):
        """The physics of a track's MJCF: with the wall pool of :mod:`mjdrive.suite.walls`
        when ``pooled`` and the walls allow it (boxes alike but for pose and size), else
        the full model (also with ``mjdrive.suite.walls.ENABLED = False``).

        Args:
            xml: The track's MJCF.
            assets: Its assets.
            d_max: The rangefinders' cutoff (m): the pool holds every wall within it.
            width: The corridor's width (m).
            pooled: Hold only the walls near the car.
        """
        if pooled and wall_pool.ENABLED:
            key = tuple(sorted(assets.items()))
            model, grid = wall_model.build(xml, key, float(d_max), float(width), wall_pool.CELL)
            if model is not None:
                physics = cls.from_model(dm_mujoco.wrapper.MjModel(wall_model.new_model(model)))
                physics.attach_walls(grid)
                return physics
        return cls.from_xml_string(xml, assets)

    def attach_walls(self, grid) -> None:
        """Keeps this (pooled) model's wall slots on the walls around the car."""
        self.wall_grid = grid
        self.wall_pool = wall_pool.WallPool(grid, self.model.ptr, self.data.ptr, self._qpos_adr)
        self.wall_pool.follow(self._qpos)

    def copy(self, share_model=False):
        new = super().copy(share_model)
        if self.wall_grid is not None:
            if share_model:
                raise ValueError(
                    "a pooled Physics cannot share its model (its wall slots follow its car); "
                    "use copy(share_model=False)"
                )
            new.attach_walls(self.wall_grid)
        return new

    @contextlib.contextmanager
    def reset_context(self):
        """dm_control's ``reset_context`` (``mj_resetData``, the block, then
        ``after_reset``'s ``mj_forward``) without the ``mj_forward`` that dm_control's
        ``reset()`` runs before the block.

        That first pass computes the default pose's kinematics, contacts and rangefinders
        (and moves the wall pool there), and the task's ``initialize_episode`` reads none
        of it: it writes the car's pose, velocities, controls and the model's friction and
        motor limits, and reads ``qpos`` and the time only. ``after_reset`` recomputes
        everything from that state (``mj_forward`` reads no output of an earlier one:
        ``qacc_warmstart`` is written by ``mj_step`` alone), so the state after the block
        is bit for bit dm_control's, one ``mj_forward`` cheaper per episode.
        """
        mujoco.mj_resetData(self._mj_model, self._mj_data)
        yield self
        self.after_reset()

    def forward(self):
        """``mj_forward``, the wall slots moved to the car first."""
        pool = getattr(self, "wall_pool", None)  # None while dm_control builds the physics
        if pool is not None:
            pool.follow(self._qpos)
        super().forward()

    def render_model_data(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The ``(MjModel, MjData)`` to draw: with a wall pool, the full model (every wall)
        holding this state; otherwise this physics' own."""
        if self.wall_grid is None:
            return self.model.ptr, self.data.ptr
        return self.wall_grid.walls.render_data(self.model.ptr, self.data.ptr)

    def render(self, *args, **kwargs):
        """dm_control's ``Physics.render``; with a wall pool, of the full model (every wall)
        holding this state, so frames look as without the pool."""
        if self.wall_grid is None:
            return super().render(*args, **kwargs)
        if self._render_twin is None:
            full = dm_mujoco.wrapper.MjModel(self.wall_grid.walls.model)
            self._render_twin = dm_mujoco.Physics.from_model(full)
        twin = self._render_twin
        self.wall_grid.walls.sync(self.model.ptr, self.data.ptr, twin.data.ptr)
        return twin.render(*args, **kwargs)

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        model = self.model.ptr
        layout = self.layout = read_layout(model)
        self._walls = layout.walls
        adr = layout.range_adr  # a slice where the eight sit in order (one cheap copy)
        contiguous = bool((np.diff(adr) == 1).all())
        self._ranges = slice(int(adr[0]), int(adr[-1]) + 1) if contiguous else adr
        self._car_body = layout.car_body
        self._wheel_geoms = layout.wheel_geoms
        self._motors = layout.motors
        self._top_wheel_speed = layout.top_wheel_speed
        self._wheel_radius = layout.wheel_radius
        self._half_track = layout.half_track
        self._qpos_adr = layout.qpos_adr
        self._qvel_adr = layout.qvel_adr
        self.diverged = False
        self.hit_wall = False  # any wall contact during the last step() (all sub-steps)
        self._mj_model, self._mj_data = model, self.data.ptr
        # Views of the data's arrays, kept: each read of ``MjData.qpos`` & co. makes a new
        # numpy view (and dm_control's ``physics.data`` wraps the data once more).
        self._qpos, self._qvel = self._mj_data.qpos, self._mj_data.qvel
        self._ctrl, self._sensordata = self._mj_data.ctrl, self._mj_data.sensordata
        self._opt = model.opt
        self._warning_counts = self._mj_data.warning.number  # a view: MuJoCo's counters
        self.wall_grid = None  # set by attach_walls
        self.wall_pool = None
        self._render_twin = None  # the full model's dm_control Physics, for render()

    def step(self, nstep: int = 1) -> None:
        """Advances ``nstep`` physics steps, evaluating sensors only after the last one
        (:func:`control_step`); :attr:`hit_wall` is any wall contact of any sub-step. A
        divergent state (a new MuJoCo warning such as ``BADQACC`` during the step, or a
        non-finite ``qpos``) sets :attr:`diverged` instead of raising, and the task ends the
        episode.

        The warning check is the one dm_control's ``check_invalid_state`` makes, made as
        ``mjdrive.vector.batch_physics`` makes it: MuJoCo's warning counts before and after,
        compared in plain Python (a context manager and numpy calls on a handful of numbers
        cost more than the check, every step). dm_control's ``suppress_physics_errors``
        does not apply to it.
        """
        data, warnings = self._mj_data, self._warning_counts
        before = warnings.tolist()
        self.hit_wall = control_step(
            self._mj_model, data, self._opt, nstep, self._walls, self.wall_pool
        )
        if any(map(operator.gt, warnings.tolist(), before)) or not all(
            map(math.isfinite, self._qpos.tolist())
        ):
            self.diverged = True

    def randomize(self, random, friction_range=None, motor_gain_range=None) -> None:
        """Draws tyre friction and motor strength factors (domain randomisation), or restores
        the nominal values when a range is ``None``."""
        model = self.model.ptr
        if not hasattr(self, "_nominal"):
            self._nominal = (
                model.geom_friction[self._wheel_geoms, 0].copy(),
                model.actuator_forcerange[self._motors].copy(),
            )
        friction, forcerange = self._nominal
        f = random.uniform(*friction_range) if friction_range else 1.0
        g = random.uniform(*motor_gain_range) if motor_gain_range else 1.0
        model.geom_friction[self._wheel_geoms, 0] = friction * f
        model.actuator_forcerange[self._motors] = forcerange * g

    def apply_action(self, command, dt: float) -> None:
        """Sets the wheel speed targets for one drive command, an ``ACTION_TABLE`` row (see
        :func:`wheel_targets`)."""
        ctrl = self._ctrl
        ctrl[0], ctrl[1] = wheel_targets(
            command,
            self.forward_speed(),
            dt,
            self._half_track,
            self._wheel_radius,
            self._top_wheel_speed,
        )

    def forward_speed(self) -> float:
        """Speed of the car along its heading (m/s, negative when reversing)."""
        a = self._qvel_adr
        vx, vy = self._qvel[a : a + 2].tolist()
        yaw = self.pose()[2]
        return vx * math.cos(yaw) + vy * math.sin(yaw)

    def time(self) -> float:
        """Simulated time (s): dm_control's ``Physics.time``, read without its wrappers."""
        return self._mj_data.time

    def ranges(self) -> np.ndarray:
        """The eight rangefinder readings (m); -1 means no wall within sight."""
        return self._sensordata[self._ranges].copy()

    def pose(self) -> tuple[float, float, float]:
        """Car ``(x, y, yaw)`` in the map frame."""
        a = self._qpos_adr
        px, py, _, w, x, y, z = self._qpos[a : a + 7].tolist()
        return px, py, math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def speed(self) -> float:
        """Planar speed of the car body (m/s), from the free joint velocity."""
        v = self._qvel[self._qvel_adr : self._qvel_adr + 2]
        return float(np.hypot(v[0], v[1]))

    def yaw_rate(self) -> float:
        """Yaw rate of the car (rad/s, counter-clockwise positive)."""
        return float(self._qvel[self._qvel_adr + 5])

    def wall_contact(self) -> bool:
        """Whether any contact involves a wall geom."""
        data = self._mj_data
        return bool(data.ncon) and not self._walls.isdisjoint(data.contact.geom.flat)

    def set_pose(self, x: float, y: float, yaw: float) -> None:
        """Puts the car at rest at a pose (wheels at rest on the ground)."""
        qpos = self.data.qpos
        a = self._qpos_adr
        qpos[a : a + 3] = (x, y, scene.CAR_REST_Z)
        qpos[a + 3 : a + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        self.data.qvel[:] = 0.0
        self.data.ctrl[:] = 0.0
        self.diverged = False
        self.hit_wall = False
        if self.wall_pool is not None:
            self.wall_pool.move(float(x), float(y))
