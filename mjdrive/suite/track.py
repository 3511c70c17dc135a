"""The ``track`` domain: drive a walled track from eight range sensors (paper, sec. 4.2-4.4).

Tasks: ``fixed_start`` (every episode from the fixed start) and ``dynamic_start`` (the start
is drawn along the whole track, heading along it, with jitter, every ``start_period``
episodes). Rewards follow the paper's eq. 2, not dm_control's [0, 1] convention: the large
collision and goal terms are the point of the study.
"""

from __future__ import annotations

import collections
import math

import mujoco
import numpy as np
from dm_control import mujoco as dm_mujoco
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from mjdrive import scene
from mjdrive.car import (
    ACTION_TABLE,
    D_MAX,
    N_RAYS,
    V_MAX,
    validate_action,
    wheel_targets,
)
from mjdrive.track import Track, load_track

SUITE = containers.TaggedTasks()

#: Seconds of simulated time per agent step (the paper's "time step").
_DEFAULT_CONTROL_TIMESTEP = 0.1
#: Sim seconds without 1 m (:data:`STALL_DISTANCE`) of new forward progress after which the
#: car counts as stuck.
_DEFAULT_STALL_TIME = 5.0
#: New forward progress (m) that restarts the stall clock.
STALL_DISTANCE = 1.0
# Reward magnitudes (eq. 2). |r_col| ~ r_goal >> r_cp >> |r_time|, the paper's hierarchy.
_DEFAULT_GOAL_REWARD = 100.0
_DEFAULT_COLLISION_PENALTY = -100.0
_DEFAULT_CHECKPOINT_REWARD = 5.0
_DEFAULT_RECROSS_PENALTY = -1.0
_DEFAULT_BACKWARD_PENALTY = -0.1
_DEFAULT_TIME_PENALTY = -0.01

# Dynamic-start defaults.
_DEFAULT_START_PERIOD = 1
_DEFAULT_LATERAL_JITTER = 0.5
_DEFAULT_YAW_JITTER = 0.15

#: Backward motion (m of arc length per step) below which r_rev's backward term is not paid.
BACKWARD_TOLERANCE = 0.02


def get_model_and_assets(track="paper"):
    """Returns the MJCF string and assets dict of ``track`` (dm_control convention)."""
    return scene.get_model_and_assets(track)


def _make(task_cls, track, random, time_limit, control_timestep, environment_kwargs, **task_kw):
    track_obj = load_track(track)
    xml, model_assets = get_model_and_assets(track)
    physics = Physics.from_xml_string(xml, model_assets)
    task = task_cls(track_obj, random=random, **task_kw)
    environment_kwargs = dict(environment_kwargs or {})
    # Accept the two timing options in either dict, as dm_control users would pass them.
    time_limit = environment_kwargs.pop("time_limit", time_limit)
    control_timestep = environment_kwargs.pop("control_timestep", control_timestep)
    if time_limit is None:
        # Long enough to drive start to goal at an average of 4 m/s.
        time_limit = max(60.0, track_obj.goal_s / 4.0)
    _check_positive("time_limit", time_limit)
    _check_positive("control_timestep", control_timestep)
    env = control.Environment(
        physics,
        task,
        time_limit=time_limit,
        control_timestep=control_timestep,
        **environment_kwargs,
    )
    task.control_timestep = env.control_timestep()  # the drive controller's ramp step
    task.time_limit = float(time_limit)  # read by mjdrive.vector, which counts steps itself
    return env


@SUITE.add("benchmarking")
def fixed_start(
    track="paper",
    time_limit=None,
    control_timestep=_DEFAULT_CONTROL_TIMESTEP,
    random=None,
    environment_kwargs=None,
    **task_kwargs,
):
    """Every episode starts at the fixed start, heading along the track (the paper's baseline)."""
    return _make(
        TrackTask,
        track,
        random,
        time_limit,
        control_timestep,
        environment_kwargs,
        dynamic_start=False,
        **task_kwargs,
    )


@SUITE.add("benchmarking")
def dynamic_start(
    track="paper",
    time_limit=None,
    control_timestep=_DEFAULT_CONTROL_TIMESTEP,
    random=None,
    environment_kwargs=None,
    **task_kwargs,
):
    """The start is drawn along the whole track every ``start_period`` episodes (the method)."""
    return _make(
        TrackTask,
        track,
        random,
        time_limit,
        control_timestep,
        environment_kwargs,
        dynamic_start=True,
        **task_kwargs,
    )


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
            command, self.forward_speed(), dt, self._half_track,
            self._wheel_radius, self._top_wheel_speed,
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


class TrackTask(base.Task):
    """Drive from the start to the goal without touching a wall.

    Args:
        track: The :class:`~mjdrive.track.Track`.
        dynamic_start: Draw the start along the track (else the fixed start).
        random: Seed or ``np.random.RandomState``.
        start_period: Episodes between two start draws (dynamic start).
        lateral_jitter: Uniform lateral start offset, +/- metres (default 0.5 for the dynamic
            start, 0 for the fixed start; a non-zero value jitters the fixed start too).
        yaw_jitter: Uniform heading offset, +/- radians (default 0.15 dynamic, 0 fixed).
        range_noise: Domain randomisation: std of Gaussian noise on each range reading (m).
        friction_range: Domain randomisation: ``(low, high)`` factor on tyre friction, drawn
            per episode.
        motor_gain_range: Domain randomisation: ``(low, high)`` factor on the motor torque
            limit, drawn per episode.
        d_max: Rangefinder cutoff (m).
        v_max: Speed normalisation (m/s).
        goal_reward, collision_penalty, checkpoint_reward, recross_penalty,
        backward_penalty, time_penalty: Reward magnitudes (eq. 2); see README.
        stall_time: Sim seconds without 1 m of new forward progress after which the car is stuck:
            the episode ends as a failure (terminal) and pays ``stall_penalty`` in r_col
            (0 disables). Without it, standing still would be worth more than any drive
            that ends in a crash, a trap for early learning.
        stall_penalty: Reward paid (in r_col) when the car stalls; default: the collision
            penalty.
    """

    def __init__(
        self,
        track: Track,
        dynamic_start: bool = False,
        random=None,
        start_period: int = _DEFAULT_START_PERIOD,
        lateral_jitter: float | None = None,
        yaw_jitter: float | None = None,
        range_noise: float = 0.0,
        friction_range: tuple[float, float] | None = None,
        motor_gain_range: tuple[float, float] | None = None,
        d_max: float = D_MAX,
        v_max: float = V_MAX,
        goal_reward: float = _DEFAULT_GOAL_REWARD,
        collision_penalty: float = _DEFAULT_COLLISION_PENALTY,
        checkpoint_reward: float = _DEFAULT_CHECKPOINT_REWARD,
        recross_penalty: float = _DEFAULT_RECROSS_PENALTY,
        backward_penalty: float = _DEFAULT_BACKWARD_PENALTY,
        time_penalty: float = _DEFAULT_TIME_PENALTY,
        stall_time: float = _DEFAULT_STALL_TIME,
        stall_penalty: float | None = None,
    ):
        super().__init__(random=random)
        # Jitter defaults: none for the fixed start (identical episodes), some for dynamic.
        if lateral_jitter is None:
            lateral_jitter = _DEFAULT_LATERAL_JITTER if dynamic_start else 0.0
        if yaw_jitter is None:
            yaw_jitter = _DEFAULT_YAW_JITTER if dynamic_start else 0.0
        if not np.isfinite(range_noise) or range_noise < 0:
            raise ValueError(
                f"range_noise must be a standard deviation >= 0 m, got {range_noise!r}"
            )
        self.friction_range = _check_range("friction_range", friction_range)
        self.motor_gain_range = _check_range("motor_gain_range", motor_gain_range)
        self.range_noise = float(range_noise)
        if not isinstance(start_period, (int, np.integer)) or start_period < 1:
            raise ValueError(f"start_period must be an integer >= 1 episode, got {start_period!r}")
        for name, value in (("d_max", d_max), ("v_max", v_max)):
            _check_positive(name, value)
        for name, value in (
            ("lateral_jitter", lateral_jitter),
            ("yaw_jitter", yaw_jitter),
            ("stall_time", stall_time),
        ):
            if not np.isfinite(value) or value < 0:
                raise ValueError(f"{name} must be a number >= 0, got {value!r}")
        if lateral_jitter > track.width / 2 - 0.8:
            raise ValueError(
                f"lateral_jitter={lateral_jitter} m would put the car into a wall of the "
                f"{track.width} m corridor; use at most {track.width / 2 - 0.8:.2f} m"
            )
        rewards = dict(
            goal_reward=goal_reward,
            collision_penalty=collision_penalty,
            checkpoint_reward=checkpoint_reward,
            recross_penalty=recross_penalty,
            backward_penalty=backward_penalty,
            time_penalty=time_penalty,
        )
        for name, value in rewards.items():
            if not np.isfinite(value):
                raise ValueError(f"{name} must be a finite number, got {value!r}")
        self.track = track
        self.dynamic_start = bool(dynamic_start)
        self.start_period = int(start_period)
        self.lateral_jitter = float(lateral_jitter)
        self.yaw_jitter = float(yaw_jitter)
        self.d_max = float(d_max)
        self.v_max = float(v_max)
        self.rewards = {k: float(v) for k, v in rewards.items()}
        self.stall_time = float(stall_time)
        if stall_penalty is None:
            stall_penalty = collision_penalty
        if not np.isfinite(stall_penalty):
            raise ValueError(f"stall_penalty must be a finite number, got {stall_penalty!r}")
        self.rewards["stall_penalty"] = float(stall_penalty)
        self._cp_s = track.checkpoint_s
        self._cp_xy = track.checkpoints
        self._cp_list = self._cp_xy.tolist()
        self._episodes = 0
        self.control_timestep = _DEFAULT_CONTROL_TIMESTEP  # set by the task factory
        self._start_s = 0.0
        self._start_pose = track.start_pose(0.0)
        self.diagnostics: dict = {}

    # ------------------------------------------------------------------ episode start
    def initialize_episode(self, physics: Physics) -> None:
        if self.dynamic_start:
            if self._episodes % self.start_period == 0:
                s = self.random.uniform(0.0, self.track.length)
                lateral = self.random.uniform(-self.lateral_jitter, self.lateral_jitter)
                yaw = self.random.uniform(-self.yaw_jitter, self.yaw_jitter)
                self._start_pose = self.track.start_pose(s, lateral, yaw)
                self._start_s = s
        else:
            self._start_s = 0.0
            lateral = self.random.uniform(-self.lateral_jitter, self.lateral_jitter)
            yaw = self.random.uniform(-self.yaw_jitter, self.yaw_jitter)
            self._start_pose = self.track.start_pose(0.0, lateral, yaw)
        self._episodes += 1
        physics.randomize(self.random, self.friction_range, self.motor_gain_range)
        physics.set_pose(*self._start_pose)
        x, y, _ = self._start_pose
        # The drawn arc length, not a projection of the jittered pose: near a polyline vertex
        # a projection can land just behind the start and put a one-lap goal 1 cm ahead.
        s = self._start_s
        self._s = s
        self._start_s = s
        self._progress = 0.0  # unwrapped forward arc length from the start
        self._max_progress = 0.0
        # Next checkpoint: the first one strictly ahead of the start.
        ahead = (self._cp_s - s) % self.track.length
        ahead[ahead < 1e-6] = self.track.length
        order = np.argsort(ahead)
        self._cp_order = order
        self._cp_ahead = ahead[order]  # unwrapped progress at which each checkpoint is passed
        self._next = 0  # index into _cp_order
        self._goal_progress = (self.track.goal_s - s) % self.track.length or self.track.length
        self._prev_xy = (x, y)
        self._speed = 0.0
        self._last_progress_time = 0.0
        self._progress_mark = 0.0
        self._goal = self._collision = self._stalled = False
        self._elapsed = 0.0
        self._start_time = self._prev_time = float(physics.data.time)
        self._terms = dict.fromkeys(("r_goal", "r_col", "r_cp", "r_rev", "r_time"), 0.0)
        super().initialize_episode(physics)
        self._update_diagnostics(physics)

    # ------------------------------------------------------------------ stepping
    def before_step(self, action, physics: Physics) -> None:
        a = validate_action(action)
        physics.apply_action(ACTION_TABLE[a], self.control_timestep)

    def after_step(self, physics: Physics) -> None:
        """Advances progress, checkpoints and reward terms once per control step."""
        now = float(physics.data.time)
        dt = max(now - self._prev_time, 1e-9)
        self._prev_time = now
        self._elapsed = now - self._start_time
        x, y, yaw = physics.pose()
        self._speed = math.hypot(x - self._prev_xy[0], y - self._prev_xy[1]) / dt  # eq. 5
        self._prev_xy = (x, y)
        r = self.rewards
        terms = dict.fromkeys(("r_goal", "r_col", "r_cp", "r_rev", "r_time"), 0.0)
        terms["r_time"] = r["time_penalty"]
        if physics.diverged or not math.isfinite(x + y):
            self._terms = terms
            self._update_diagnostics(physics)
            return
        s, _ = self.track.project(x, y, s_hint=self._s)
        ds = self.track.forward_distance(self._s, s)
        self._s = s
        before = self._progress
        self._progress += ds
        if ds < -BACKWARD_TOLERANCE:
            terms["r_rev"] += r["backward_penalty"]
        # Re-crossing the last passed checkpoint backwards.
        if self._next > 0 and before >= self._cp_ahead[self._next - 1] > self._progress:
            terms["r_rev"] += r["recross_penalty"]
        # New checkpoints (passed for the first time this episode).
        while self._next < len(self._cp_ahead) and self._progress >= self._cp_ahead[self._next]:
            if self._cp_ahead[self._next] > self._max_progress:
                terms["r_cp"] += r["checkpoint_reward"]
            self._next += 1
        self._max_progress = max(self._max_progress, self._progress)
        if self._max_progress >= self._progress_mark + STALL_DISTANCE:
            self._progress_mark = self._max_progress
            self._last_progress_time = self._elapsed
        if self._progress >= self._goal_progress:
            self._goal = True
            terms["r_goal"] = r["goal_reward"]
        if physics.hit_wall:
            self._collision = True
            terms["r_col"] = r["collision_penalty"]
        elif (
            self.stall_time
            and not self._goal
            and self._elapsed - self._last_progress_time > self.stall_time
        ):
            self._stalled = True
            terms["r_col"] = r["stall_penalty"]
        self._terms = terms
        self._update_diagnostics(physics, (x, y, yaw))

    # ------------------------------------------------------------------ dm_control hooks
    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """The paper's 10-float state S_t (eq. 4-8)."""
        return collections.OrderedDict(state=self.state(physics))

    def state(self, physics: Physics) -> np.ndarray:
        ranges = physics.ranges()
        if self.range_noise:
            hit = ranges >= 0
            ranges[hit] += self.random.normal(0.0, self.range_noise, size=int(hit.sum()))
            ranges[hit] = np.maximum(ranges[hit], 0.0)
        x, y, yaw = physics.pose()
        cx, cy = self._cp_list[self._cp_order[min(self._next, len(self._cp_order) - 1)]]
        err = (yaw - math.atan2(cy - y, cx - x) + math.pi) % (2 * math.pi) - math.pi  # eq. 7
        out = np.empty(10, dtype=np.float32)
        out[:8] = ranges
        out[:8][(ranges < 0) | (ranges > self.d_max)] = self.d_max  # a miss reads d_max
        out[:8] *= 1.0 / self.d_max
        out[8] = min(self._speed / self.v_max, 1.0)
        out[9] = math.pi if err == -math.pi else err
        if not np.isfinite(out).all():
            out[~np.isfinite(out)] = 0.0
        return out

    def get_reward(self, physics: Physics) -> float:
        return float(sum(self._terms.values()))

    def get_termination(self, physics: Physics):
        """Terminal (discount 0) on collision, stall, divergence or goal.

        The time limit (a truncation, discount 1) is dm_control's ``Environment``'s job.
        """
        if self._collision or self._stalled or physics.diverged or self._goal:
            return 0.0
        return None

    def observation_spec(self, physics):
        return collections.OrderedDict(
            state=specs.BoundedArray(
                (10,),
                np.float32,
                minimum=np.array([0.0] * 9 + [-np.pi], np.float32),
                maximum=np.array([1.0] * 9 + [np.pi], np.float32),
                name="state",
            )
        )

    def action_spec(self, physics):
        return specs.DiscreteArray(len(ACTION_TABLE), dtype=np.int64, name="action")

    # ------------------------------------------------------------------ diagnostics
    def _update_diagnostics(self, physics: Physics, pose=None) -> None:
        x, y, yaw = pose if pose is not None else physics.pose()
        self.diagnostics = {
            "arc_length": self._s,
            "start_arc_length": self._start_s,
            "distance": self._max_progress,
            "progress": self._progress,
            "checkpoint": int(self._cp_order[min(self._next, len(self._cp_order) - 1)]),
            "checkpoints_passed": int(
                np.searchsorted(self._cp_ahead, self._max_progress, side="right")
            ),
            "collision": self._collision,
            "stalled": self._stalled,
            "goal": self._goal,
            "diverged": bool(physics.diverged),
            "sim_time": self._elapsed,
            "speed": self._speed,
            "x": x,
            "y": y,
            "yaw": yaw,
            **self._terms,
        }


def _check_range(name, value):
    if value is None:
        return None
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be None or a (low, high) pair of factors, got {value!r}"
        ) from None
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo <= hi):
        raise ValueError(f"{name} must satisfy 0 < low <= high, got {value!r}")
    return lo, hi


def _check_positive(name, value):
    try:
        ok = np.isfinite(value) and value > 0
    except TypeError:
        ok = False
    if not ok:
        raise ValueError(f"{name} must be a positive number, got {value!r}")
