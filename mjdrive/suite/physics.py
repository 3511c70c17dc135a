"""The ``track`` domain's physics: named accessors for the car, and a control step that
checks for wall contact after every physics sub-step but reads the rangefinders once."""

from __future__ import annotations

import math

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control

from mjdrive import scene
from mjdrive.car import N_RAYS, wheel_targets


class Physics(dm_mujoco.Physics):
    """Physics with named accessors for the car; rangefinders run once per control step."""

    _SENSOR_BIT = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

    def _reload_from_data(self, data):
        super()._reload_from_data(data)
        model = self.model.ptr
        self._wall_mask = np.zeros(model.ngeom, dtype=bool)
        for i in range(model.ngeom):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or ""
            self._wall_mask[i] = name.startswith("wall_")
        self._range_adr = np.array(
            [model.sensor_adr[model.sensor(f"range_{i}").id] for i in range(N_RAYS)]
        )
        self._car_body = model.body("car").id
        self._wheel_geoms = np.array([model.geom("wheel_left").id, model.geom("wheel_right").id])
        self._motors = np.array([model.actuator("motor_left").id, model.actuator("motor_right").id])
        self._top_wheel_speed = float(model.actuator_ctrlrange[model.actuator("motor_left").id, 1])
        self._wheel_radius = float(model.geom_size[model.geom("wheel_left").id, 0])
        left, right = model.body("wheel_left").id, model.body("wheel_right").id
        self._half_track = 0.5 * abs(float(model.body_pos[left, 1] - model.body_pos[right, 1]))
        self._qpos_adr = model.jnt_qposadr[model.joint("car_root").id]
        self._qvel_adr = model.jnt_dofadr[model.joint("car_root").id]
        self.diverged = False
        self.hit_wall = False  # any wall contact during the last step() (all sub-steps)
        self._mj_model, self._mj_data = model, self.data.ptr
        self._qpos = self._mj_data.qpos

    def step(self, nstep: int = 1) -> None:
        """Advances ``nstep`` physics steps, evaluating sensors only after the last one.

        Rangefinders cost about half the physics time; the agent reads them once per
        control step, so they are disabled during the sub-steps. Wall contact is checked
        after *every* sub-step (:attr:`hit_wall`): a car that hits a wall at speed can bounce
        clear within one control step, and a check at its end alone would miss the crash. A
        divergent state sets :attr:`diverged` instead of raising, and the task ends the
        episode.
        """
        model, data = self._mj_model, self._mj_data
        model.opt.disableflags |= self._SENSOR_BIT
        hit = False
        try:
            with self.check_invalid_state():
                mujoco.mj_step2(model, data)
                for _ in range(nstep - 1):
                    mujoco.mj_step(model, data)  # collision runs on each sub-step's state
                    hit = hit or self.wall_contact()
                model.opt.disableflags &= ~self._SENSOR_BIT
                mujoco.mj_step1(model, data)
                hit = hit or self.wall_contact()
        except control.PhysicsError:
            self.diverged = True
        finally:
            model.opt.disableflags &= ~self._SENSOR_BIT
        if not np.isfinite(data.qpos).all():
            self.diverged = True
        self.hit_wall = hit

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
        """Sets the wheel speed targets for one ``ACTION_TABLE`` row (see :func:`wheel_targets`)."""
        ctrl = self._mj_data.ctrl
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
        vx, vy = self._mj_data.qvel[a : a + 2].tolist()
        yaw = self.pose()[2]
        return vx * math.cos(yaw) + vy * math.sin(yaw)

    def ranges(self) -> np.ndarray:
        """The eight rangefinder readings (m); -1 means no wall within sight."""
        return self._mj_data.sensordata[self._range_adr]  # fancy indexing copies

    def pose(self) -> tuple[float, float, float]:
        """Car ``(x, y, yaw)`` in the map frame."""
        a = self._qpos_adr
        px, py, _, w, x, y, z = self._qpos[a : a + 7].tolist()
        return px, py, math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def speed(self) -> float:
        """Planar speed of the car body (m/s), from the free joint velocity."""
        v = self.data.qvel[self._qvel_adr : self._qvel_adr + 2]
        return float(np.hypot(v[0], v[1]))

    def yaw_rate(self) -> float:
        """Yaw rate of the car (rad/s, counter-clockwise positive)."""
        return float(self.data.qvel[self._qvel_adr + 5])

    def wall_contact(self) -> bool:
        """Whether any contact involves a wall geom."""
        data = self._mj_data
        ncon = data.ncon
        if ncon == 0:
            return False
        return bool(self._wall_mask[data.contact.geom[:ncon]].any())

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
