"""The physics of N cars: one ``MjData`` each, stepped by a pool of threads.

Each car's control step is the single env's: ``mjdrive.suite.physics.control_step``
(``mj_step2``, ``n_sub - 1`` times ``mj_step`` with a wall-contact check after each, then
``mj_step1`` with the sensors on, so the rangefinders are evaluated once, on the new state),
on the layout ``mjdrive.suite.physics.read_layout`` reads.
``mj_step`` drops the GIL, so T threads step T cars at once.

Why the threads do not share one ``MjModel``: the sensor trick switches the rangefinders off
on the *model* (``opt.disableflags``) for the sub-steps and on again for the final
``mj_step1``. Threads toggling one shared flag race: a car's final ``mj_step1`` could run
while another thread has the sensors off, and return stale ranges. So every thread steps its
cars with its own copy of the model (``T`` copies of a read-only model, bit-identical to the
single env's, so which thread steps which car changes nothing). With domain randomisation
(``friction_range``, ``motor_gain_range``), which writes tyre friction and motor torque into
the model every episode, each car has its own model copy instead, and only the thread that
steps a car touches its flags.

With a wall pool (``mjdrive.suite.walls``: the model holds only the walls near its car, and
the slots follow the car), each car has its own model copy too: the pool writes the model.

Resets, rendering and the model edits of domain randomisation run on the calling thread
between steps, while no worker runs.
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np
from dm_control.rl.control import PhysicsError

from mjdrive import scene
from mjdrive.car import N_RAYS
from mjdrive.elementwise import map_float
from mjdrive.suite.physics import control_step, read_layout
from mjdrive.suite.walls import WallPool
from mjdrive.vector.pool import StepPool

_ACTUATION_BIT = int(mujoco.mjtDisableBit.mjDSBL_ACTUATION)


class BatchPhysics:
    """N cars on copies of one model, with their state gathered into ``(N, ...)`` arrays.

    Args:
        model: The track's ``MjModel`` (copied; the argument itself is never changed).
        num_envs: Number of cars N.
        num_threads: Threads that step the cars (the caller included), 1 .. N.
        n_sub_steps: Physics steps per control step.
        per_car_models: One model copy per car (domain randomisation) instead of one per
            thread.
        wall_grid: The ``mjdrive.suite.walls.WallGrid`` of a pooled ``model`` (the single
            env's ``physics.wall_grid``): each car gets its own model copy and wall pool.

    Attributes (row i is car i; refreshed after every :meth:`step` and car reset):
        ctrl: ``(N, 2)`` wheel targets; write them before :meth:`step`.
        qpos, qvel: ``(N, nq)``, ``(N, nv)`` copies of the state.
        ranges: ``(N, 8)`` rangefinder readings (m; -1 = no wall in sight).
        time: ``(N,)`` sim time.
        hit_wall: ``(N,)`` any wall contact during the last control step (all sub-steps).
        diverged: ``(N,)`` the physics went bad this episode (a MuJoCo warning such as
            ``BADQACC`` during a step, or a non-finite ``qpos``).
        x, y, yaw: ``(N,)`` car pose in the map frame.
        paused: ``(N,)`` cars :meth:`step` leaves as they are (their state stands still).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        num_envs: int,
        num_threads: int,
        n_sub_steps: int,
        per_car_models: bool = False,
        wall_grid=None,
    ):
        n = self.num_envs = int(num_envs)
        self.n_sub_steps = int(n_sub_steps)
        self._read_layout(model)
        self.wall_grid = wall_grid
        if per_car_models or wall_grid is not None:
            self._car_models = [copy.copy(model) for _ in range(n)]
            self._thread_models = []
        else:
            self._car_models = []
            self._thread_models = [copy.copy(model) for _ in range(num_threads)]
        models = self._car_models or [self._thread_models[0]] * n
        self._datas = [mujoco.MjData(m) for m in models]
        self._pools: list[WallPool | None] = [None] * n
        if wall_grid is not None:
            self._pools = [
                WallPool(wall_grid, m, d, self._qpos_adr)
                for m, d in zip(models, self._datas, strict=True)
            ]
        self._nominal = [
            (
                m.geom_friction[self._wheel_geoms, 0].copy(),
                m.actuator_forcerange[self._motors].copy(),
            )
            for m in self._car_models
        ]
        self._car_opts = [m.opt for m in self._car_models]
        self._thread_opts = [m.opt for m in self._thread_models]
        # Views into each MjData (its buffers never move), read by the workers.
        d = self._datas
        self._qpos_v = [x.qpos for x in d]
        self._qvel_v = [x.qvel for x in d]
        self._sens_v = [x.sensordata for x in d]
        self._ctrl_v = [x.ctrl for x in d]
        self._warn_v = [x.warning.number for x in d]
        self.ctrl = np.zeros((n, 2))
        self.qpos = np.zeros((n, model.nq))
        self.qvel = np.zeros((n, model.nv))
        self._sens = np.zeros((n, model.nsensordata))
        self.time = np.zeros(n)
        self.hit_wall = np.zeros(n, dtype=bool)
        self.diverged = np.zeros(n, dtype=bool)
        self._warn_before = np.zeros((n, len(self._warn_v[0])), dtype=self._warn_v[0].dtype)
        self._warn_after = np.zeros_like(self._warn_before)
        self.ranges = np.zeros((n, N_RAYS))
        self.x, self.y, self.yaw = np.zeros(n), np.zeros(n), np.zeros(n)
        self.paused = np.zeros(n, dtype=bool)
        self._order = list(range(n))  # the cars a step runs, item k -> car _order[k]
        self._pool = StepPool(self._step_item, num_threads)

    @property
    def num_threads(self) -> int:
        return self._pool.num_threads

    def _read_layout(self, model: mujoco.MjModel) -> None:
        """The names ``mjdrive.suite.physics.Physics`` reads, from the same model."""
        layout = self.layout = read_layout(model)
        self._walls, self._range_adr = layout.walls, layout.range_adr
        self._wheel_geoms, self._motors = layout.wheel_geoms, layout.motors
        self.top_wheel_speed, self.wheel_radius = layout.top_wheel_speed, layout.wheel_radius
        self.half_track = layout.half_track
        self._qpos_adr, self._qvel_adr = layout.qpos_adr, layout.qvel_adr

    # ------------------------------------------------------------------ stepping
    def step(self) -> None:
        """One control step of every car with the wheel targets in :attr:`ctrl`, but the
        :attr:`paused` ones."""
        if self.paused.any():
            self._order = np.flatnonzero(~self.paused).tolist()
        elif len(self._order) != self.num_envs:
            self._order = list(range(self.num_envs))
        self._pool.run(len(self._order))
        bad = (self._warn_after > self._warn_before).any(axis=1)
        bad |= ~np.isfinite(self.qpos).all(axis=1)
        bad &= ~self.paused  # a paused car's warning counts are those of its last step
        self.diverged |= bad
        self._refresh(slice(None))

    def _step_item(self, thread: int, k: int) -> None:
        self._step_car(thread, self._order[k])

    def _step_car(self, thread: int, i: int) -> None:
        """Runs on a worker: one control step of car ``i`` (``Physics.step``'s sequence)."""
        if self._car_models:
            m, opt = self._car_models[i], self._car_opts[i]
        else:
            m, opt = self._thread_models[thread], self._thread_opts[thread]
        d = self._datas[i]
        self._ctrl_v[i][:2] = self.ctrl[i]
        self._warn_before[i] = self._warn_v[i]
        hit = control_step(m, d, opt, self.n_sub_steps, self._walls, self._pools[i])
        self.hit_wall[i] = hit
        self._warn_after[i] = self._warn_v[i]
        self.qpos[i] = self._qpos_v[i]
        self.qvel[i] = self._qvel_v[i]
        self._sens[i] = self._sens_v[i]
        self.time[i] = d.time

    def _refresh(self, rows) -> None:
        """Derived per-car arrays (ranges, pose) of ``rows`` from the gathered state."""
        a = self._qpos_adr
        q = self.qpos[rows]
        w, qx, qy, qz = q[:, a + 3], q[:, a + 4], q[:, a + 5], q[:, a + 6]
        yaw = map_float(math.atan2, 2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
        if isinstance(rows, slice):
            self.ranges = self._sens[:, self._range_adr]
            self.x, self.y, self.yaw = q[:, a].copy(), q[:, a + 1].copy(), yaw
        else:
            self.ranges[rows] = self._sens[np.ix_(rows, self._range_adr)]
            self.x[rows], self.y[rows], self.yaw[rows] = q[:, a], q[:, a + 1], yaw

    def forward_speed(self) -> np.ndarray:
        """``(N,)`` speed of each car along its heading (m/s, negative when reversing)."""
        v = self._qvel_adr
        vx, vy = self.qvel[:, v], self.qvel[:, v + 1]
        return vx * map_float(math.cos, self.yaw) + vy * map_float(math.sin, self.yaw)

    # ------------------------------------------------------------------ resets
    def _model(self, i: int) -> mujoco.MjModel:
        return self._car_models[i] if self._car_models else self._thread_models[0]

    def begin_reset(self, i: int) -> None:
        """``mj_resetData``, as the single env's ``Physics.reset_context`` enters (no
        forward pass: the reset reads none of it, and :meth:`end_reset`'s recomputes it
        all)."""
        mujoco.mj_resetData(self._model(i), self._datas[i])

    def randomize(self, i: int, random, friction_range=None, motor_gain_range=None) -> None:
        """Tyre friction and motor torque factors of car ``i`` (``Physics.randomize``)."""
        if not self._car_models:
            raise RuntimeError("domain randomisation needs per_car_models=True")
        m = self._car_models[i]
        friction, forcerange = self._nominal[i]
        f = random.uniform(*friction_range) if friction_range else 1.0
        g = random.uniform(*motor_gain_range) if motor_gain_range else 1.0
        m.geom_friction[self._wheel_geoms, 0] = friction * f
        m.actuator_forcerange[self._motors] = forcerange * g

    def set_pose(self, i: int, x: float, y: float, yaw: float) -> None:
        """Puts car ``i`` at rest at a pose (``Physics.set_pose``)."""
        d = self._datas[i]
        qpos, a = d.qpos, self._qpos_adr
        qpos[a : a + 3] = (x, y, scene.CAR_REST_Z)
        qpos[a + 3 : a + 7] = (np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        self.diverged[i] = False
        self.hit_wall[i] = False
        pool = self._pools[i]
        if pool is not None:
            pool.move(float(x), float(y))

    def end_reset(self, i: int) -> None:
        """The forward pass dm_control's ``reset_context`` ends with; gathers car ``i``.

        Raises:
            PhysicsError: the start state is invalid (as ``dm_control`` raises it).
        """
        m, d = self._model(i), self._datas[i]
        pool = self._pools[i]
        if pool is not None:
            pool.follow(d.qpos)
        if self._forward(m, d):
            raise PhysicsError(f"car {i}: the physics state at the episode start is invalid")
        self.qpos[i], self.qvel[i], self._sens[i], self.time[i] = (
            d.qpos,
            d.qvel,
            d.sensordata,
            d.time,
        )

    def refresh_rows(self, rows: np.ndarray) -> None:
        """Refreshes the derived arrays of the cars just reset."""
        self._refresh(rows)

    @staticmethod
    def _forward(m: mujoco.MjModel, d: mujoco.MjData) -> bool:
        """``mj_forward`` with actuation off; whether it raised a new MuJoCo warning."""
        before = d.warning.number.copy()
        flags = m.opt.disableflags
        m.opt.disableflags = flags | _ACTUATION_BIT
        try:
            mujoco.mj_forward(m, d)
        finally:
            m.opt.disableflags = flags
        return bool((d.warning.number > before).any())

    # ------------------------------------------------------------------ rendering, closing
    def model_and_data(self, i: int) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The ``(MjModel, MjData)`` pair of car ``i``, for ``mjdrive.render.render_frame``:
        with a wall pool, the full model (every wall) holding car ``i``'s state."""
        if self.wall_grid is not None:
            return self.wall_grid.walls.render_data(self._model(i), self._datas[i])
        return self._model(i), self._datas[i]

    def close(self, wait: bool = True) -> None:
        """Stops the worker threads (see :meth:`StepPool.close`)."""
        self._pool.close(wait)
