"""A hand-written, minimal Gymnasium env over the same MJCF as ``mjdrive/Track-v1``.

It is the yardstick for ``benchmarks/env_speed.py``: raw ``mujoco`` bindings, the same
sub-steps per control step and the same sensor trick as ``mjdrive.suite.physics.Physics.step``
(rangefinders disabled during the sub-steps, evaluated once by the final ``mj_step1``), the
same 10-float state (8 ranges / d_max with misses -> 1, v / v_max from the position change,
heading error toward the next checkpoint using ``Track.project`` with ``s_hint``), reward
``-0.01 + progress`` (metres of arc length this step), termination on wall contact and
truncation on a stall (no new checkpoint for 20 s) or the time limit. No dm_control, no
diagnostics dict, no validation: minimal, but the same work per step.

The same physics work includes the walls: like the envs, it steps the pooled model of
``mjdrive.suite.wall_model`` (the walls near the car, in slots that a
``mjdrive.suite.walls.WallPool`` moves with the car before every physics call that runs
collision or sensors; readings bit-identical to every wall's), so a ratio against it
measures the envs' Python, not a wall count. ``MinimalTrackEnv(track, pooled=False)`` steps
the full model (every wall box of the MJCF), the cost of a step without the pool.
"""

from __future__ import annotations

import math

import gymnasium
import mujoco
import numpy as np
from gymnasium import spaces

from mjdrive import scene
from mjdrive.car import ACTION_TABLE, wheel_targets
from mjdrive.centerline import load_track
from mjdrive.suite import wall_model, walls

CONTROL_TIMESTEP = 0.1
D_MAX = 20.0
V_MAX = 20.0
STALL_TIME = 5.0  # s without 1 m of new progress: stuck (terminal), as in the task
TIME_PENALTY = -0.01
_SENSOR_BIT = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)


def load_model(track: str, pooled: bool = True):
    """``(MjModel, MjData, WallPool or None)`` of the track's MJCF (as ``mjdrive.scene``
    ships it): the pooled model and its wall pool, as the envs build them
    (``mjdrive.suite.physics.Physics.for_track``), or with ``pooled=False`` (or walls that
    cannot be pooled) the full model and ``None``."""
    xml, assets = scene.get_model_and_assets(track)
    if pooled:
        width = load_track(track).width
        shared, grid = wall_model.build(xml, tuple(sorted(assets.items())), D_MAX, width)
        if shared is not None:
            model = wall_model.new_model(shared)
            data = mujoco.MjData(model)
            qpos_adr = int(model.jnt_qposadr[model.joint("car_root").id])
            return model, data, walls.WallPool(grid, model, data, qpos_adr)
    model = mujoco.MjModel.from_xml_string(xml, assets)
    return model, mujoco.MjData(model), None


def wall_mask(model) -> np.ndarray:
    """Boolean per geom: is it a wall (``wall_left_i`` / ``wall_right_i``)."""
    return np.array(
        [
            (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith("wall_")
            for i in range(model.ngeom)
        ]
    )


def control_step(model, data, nsub: int, walls: np.ndarray, pool=None) -> bool:
    """``nsub`` physics steps with sensors evaluated once, after the last one; returns
    whether any sub-step touched a wall geom (``walls``: boolean mask over geoms).

    The same call sequence as ``mjdrive.suite.physics.Physics.step`` (minus its divergence
    check): finish the pending step, ``nsub - 1`` full steps without sensors, each followed
    by a wall-contact check, then ``mj_step1`` with sensors so ``sensordata`` matches the
    new state; a pooled model's ``pool`` follows the car before each of those calls.
    """
    model.opt.disableflags |= _SENSOR_BIT
    mujoco.mj_step2(model, data)
    hit = False
    for _ in range(nsub - 1):
        if pool is not None:
            pool.follow(data.qpos)
        mujoco.mj_step(model, data)
        hit = hit or _touches(data, walls)
    model.opt.disableflags &= ~_SENSOR_BIT
    if pool is not None:
        pool.follow(data.qpos)
    mujoco.mj_step1(model, data)
    return hit or _touches(data, walls)


def _touches(data, walls: np.ndarray) -> bool:
    n = data.ncon
    return n > 0 and bool(walls[data.contact.geom[:n]].any())


class MinimalTrackEnv(gymnasium.Env):
    """``mjdrive/Track-v1`` (fixed start) written directly against ``mujoco``.

    Args:
        track: A shipped track's name.
        pooled: Step the pooled model (the walls near the car), as the envs do; ``False``:
            the full model, every wall.
    """

    metadata = {"render_modes": [], "render_fps": 10}

    def __init__(self, track: str = "paper", pooled: bool = True):
        self.model, self.data, self.pool = load_model(track, pooled)
        m = self.model
        self.track = load_track(track)
        self.nsub = int(round(CONTROL_TIMESTEP / m.opt.timestep))
        self.dt = self.nsub * m.opt.timestep
        self._wall = wall_mask(m)
        self._range_adr = np.array([m.sensor_adr[m.sensor(f"range_{i}").id] for i in range(8)])
        self._qadr = int(m.jnt_qposadr[m.joint("car_root").id])
        self._top = float(m.actuator_ctrlrange[m.actuator("motor_left").id, 1])
        self._radius = float(m.geom_size[m.geom("wheel_left").id, 0])
        self._half_track = abs(float(m.body_pos[m.body("wheel_left").id, 1]))
        self._vadr = int(m.jnt_dofadr[m.joint("car_root").id])
        self._cp_xy = self.track.checkpoints
        self._cp_s = self.track.checkpoint_s
        self._length = self.track.length
        self._start = self.track.start_pose(0.0)
        self._step_limit = int(math.ceil(max(60.0, self.track.goal_s / 4.0) / self.dt))
        self._goal_progress = self.track.goal_s
        lo = np.array([0.0] * 9 + [-np.pi], np.float32)
        hi = np.array([1.0] * 9 + [np.pi], np.float32)
        self.observation_space = spaces.Box(lo, hi, (10,), np.float32)
        self.action_space = spaces.Discrete(len(ACTION_TABLE))

    # ------------------------------------------------------------------ helpers
    def _pose(self):
        q = self.data.qpos
        a = self._qadr
        w, x, y, z = q[a + 3 : a + 7]
        return q[a], q[a + 1], math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def _obs(self, x, y, yaw):
        r = self.data.sensordata[self._range_adr]
        out = np.empty(10, np.float32)
        out[:8] = np.where((r < 0) | (r > D_MAX), D_MAX, r) / D_MAX
        out[8] = min(self._speed / V_MAX, 1.0)
        cp = self._cp_xy[self._cp_order[min(self._next, len(self._cp_order) - 1)]]
        e = yaw - math.atan2(cp[1] - y, cp[0] - x)
        out[9] = (e + math.pi) % (2 * math.pi) - math.pi
        return out

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        x, y, yaw = self._start
        a = self._qadr
        d.qpos[a : a + 7] = (x, y, scene.CAR_REST_Z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        if self.pool is not None:
            self.pool.move(x, y)  # mj_resetData put the slots back: rewrite them
        mujoco.mj_forward(m, d)
        s, _ = self.track.project(x, y)
        self._s = s
        ahead = (self._cp_s - s) % self._length
        ahead[ahead < 1e-6] = self._length
        self._cp_order = np.argsort(ahead)
        self._cp_ahead = ahead[self._cp_order]
        self._next = 0
        self._progress = self._max_progress = 0.0
        self._xy = (x, y)
        self._speed = 0.0
        self._t = 0
        self._last_progress_t = 0
        self._mark = 0.0
        return self._obs(x, y, yaw), {}

    def step(self, action):
        d = self.data
        _, _, yaw = self._pose()
        v = d.qvel[self._vadr] * math.cos(yaw) + d.qvel[self._vadr + 1] * math.sin(yaw)
        d.ctrl[0], d.ctrl[1] = wheel_targets(
            ACTION_TABLE[int(action)], v, self.dt, self._half_track, self._radius, self._top
        )
        hit = control_step(self.model, d, self.nsub, self._wall, self.pool)
        self._t += 1
        x, y, yaw = self._pose()
        self._speed = math.hypot(x - self._xy[0], y - self._xy[1]) / self.dt
        self._xy = (x, y)
        s, _ = self.track.project(x, y, s_hint=self._s)
        ds = (s - self._s) % self._length
        if ds > self._length / 2:
            ds -= self._length
        self._s = s
        self._progress += ds
        reward = TIME_PENALTY + ds
        while self._next < len(self._cp_ahead) and self._progress >= self._cp_ahead[self._next]:
            self._next += 1
        self._max_progress = max(self._max_progress, self._progress)
        if self._max_progress >= self._mark + 1.0:
            self._mark, self._last_progress_t = self._max_progress, self._t
        stalled = (self._t - self._last_progress_t) * self.dt > STALL_TIME
        terminated = bool(hit or stalled or self._progress >= self._goal_progress)
        truncated = bool(self._t >= self._step_limit)
        return self._obs(x, y, yaw), reward, terminated, truncated, {}
