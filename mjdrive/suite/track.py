"""The ``track`` domain: drive a walled track from eight range sensors (paper, sec. 4.2-4.4).

Tasks: ``fixed_start`` (every episode from the fixed start) and ``dynamic_start`` (the start
is drawn along the whole track, heading along it, with jitter, every ``start_period``
episodes), with the paper's seven discrete actions; ``continuous_fixed_start`` and
``continuous_dynamic_start`` are the same tasks with a ``BoundedArray`` action
``(speed, steer)`` in [-1, 1]^2 (:func:`mjdrive.car.continuous_command`). Rewards follow
the paper's eq. 2, not dm_control's [0, 1] convention: the large collision and goal terms
are the point of the study. The physics is in :mod:`mjdrive.suite.physics`.

Why one module of ~500 lines: like a dm_control suite domain (``cartpole.py``), it holds the
task factories and the one ``Task`` whose hooks share the episode state; the physics
accessors are in :mod:`mjdrive.suite.physics`, the car in :mod:`mjdrive.car`.
"""

from __future__ import annotations

import collections

import numpy as np
from dm_control.rl import control
from dm_control.suite import base
from dm_control.utils import containers
from dm_env import specs

from mjdrive import checks, scene
from mjdrive.car import (
    ACTION_COMMANDS,
    CONTINUOUS_HIGH,
    CONTINUOUS_LOW,
    D_MAX,
    STATE_DIM,
    V_MAX,
    continuous_command,
    validate_action,
    validate_continuous_action,
)
from mjdrive.centerline import Track, load_track
from mjdrive.rules import Rules
from mjdrive.suite.physics import Physics

__all__ = [
    "SUITE",
    "TrackTask",
    "get_model_and_assets",
    "fixed_start",
    "dynamic_start",
    "continuous_fixed_start",
    "continuous_dynamic_start",
]

SUITE = containers.TaggedTasks()

#: Seconds of simulated time per agent step (the paper's "time step").
_DEFAULT_CONTROL_TIMESTEP = 0.1
#: Sim seconds without 1 m (``mjdrive.rules.STALL_DISTANCE``) of new forward progress after
#: which the car counts as stuck.
_DEFAULT_STALL_TIME = 5.0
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


def get_model_and_assets(track="paper"):
    """Returns the MJCF string and assets dict of ``track`` (dm_control convention)."""
    return scene.get_model_and_assets(track)


def _make(task_cls, track, random, time_limit, control_timestep, environment_kwargs, **task_kw):
    environment_kwargs = checks.mapping("environment_kwargs", environment_kwargs)
    # Accept the two timing options in either dict, as dm_control users would pass them.
    time_limit = environment_kwargs.pop("time_limit", time_limit)
    control_timestep = environment_kwargs.pop("control_timestep", control_timestep)
    time_limit = checks.optional_real("time_limit", time_limit, positive=True)
    control_timestep = checks.real("control_timestep", control_timestep, positive=True)
    checks.seed("random", random)
    track_obj = load_track(track)
    xml, model_assets = get_model_and_assets(track)
    task = task_cls(track_obj, random=random, **task_kw)
    # The walls near the car only (mjdrive.suite.walls), but for range noise: its draws
    # count the rays that hit a wall at any distance, so it needs every wall.
    physics = Physics.for_track(
        xml, model_assets, task.d_max, track_obj.width, pooled=not task.range_noise
    )
    if time_limit is None:
        # Long enough to drive start to goal at an average of 4 m/s.
        time_limit = max(60.0, track_obj.goal_s / 4.0)
    n_sub = control_timestep / physics.timestep()
    if abs(n_sub - round(n_sub)) > 1e-6 or round(n_sub) < 1:
        raise ValueError(
            f"control_timestep={control_timestep!r} s must be a whole multiple of the physics "
            f"timestep ({physics.timestep():g} s), e.g. 0.1"
        )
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


@SUITE.add("benchmarking", "continuous")
def continuous_fixed_start(
    track="paper",
    time_limit=None,
    control_timestep=_DEFAULT_CONTROL_TIMESTEP,
    random=None,
    environment_kwargs=None,
    **task_kwargs,
):
    """``fixed_start`` with the continuous action ``(speed, steer)`` in [-1, 1]^2."""
    return _make(
        TrackTask,
        track,
        random,
        time_limit,
        control_timestep,
        environment_kwargs,
        dynamic_start=False,
        continuous=True,
        **task_kwargs,
    )


@SUITE.add("benchmarking", "continuous")
def continuous_dynamic_start(
    track="paper",
    time_limit=None,
    control_timestep=_DEFAULT_CONTROL_TIMESTEP,
    random=None,
    environment_kwargs=None,
    **task_kwargs,
):
    """``dynamic_start`` with the continuous action ``(speed, steer)`` in [-1, 1]^2."""
    return _make(
        TrackTask,
        track,
        random,
        time_limit,
        control_timestep,
        environment_kwargs,
        dynamic_start=True,
        continuous=True,
        **task_kwargs,
    )


class TrackTask(base.Task):
    """Drive from the start to the goal without touching a wall.

    Args:
        track: The :class:`~mjdrive.centerline.Track`.
        dynamic_start: Draw the start along the track (else the fixed start).
        continuous: The action is ``(speed, steer)`` in [-1, 1]^2 (a ``BoundedArray``,
            mapped by :func:`mjdrive.car.continuous_command`) instead of an int in 0..6. A
            NaN, inf or out-of-range action raises ``ValueError``; it is never clipped.
        random: Seed or ``np.random.RandomState``.
        start_period: Episodes between two start draws (dynamic start).
        fixed_start_fraction: Dynamic start: the share of start draws that put the car at the
            fixed start instead (a curriculum knob; the jitter applies as to any draw). 0, the
            default, is the paper's method and draws no extra random number.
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
        goal_reward: Reward magnitude (eq. 2; see README), as are the five below.
        collision_penalty: Reward magnitude (eq. 2).
        checkpoint_reward: Reward magnitude (eq. 2).
        recross_penalty: Reward magnitude (eq. 2).
        backward_penalty: Reward magnitude (eq. 2).
        time_penalty: Reward magnitude (eq. 2).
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
        continuous: bool = False,
        random=None,
        start_period: int = _DEFAULT_START_PERIOD,
        fixed_start_fraction: float = 0.0,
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
        super().__init__(random=checks.seed("random", random))
        if not isinstance(track, Track):
            track = load_track(track)
        lateral_jitter = checks.optional_real("lateral_jitter", lateral_jitter, minimum=0)
        yaw_jitter = checks.optional_real("yaw_jitter", yaw_jitter, minimum=0)
        # Jitter defaults: none for the fixed start (identical episodes), some for dynamic.
        if lateral_jitter is None:
            lateral_jitter = _DEFAULT_LATERAL_JITTER if dynamic_start else 0.0
        if yaw_jitter is None:
            yaw_jitter = _DEFAULT_YAW_JITTER if dynamic_start else 0.0
        self.range_noise = checks.real(
            "range_noise (a standard deviation, m)", range_noise, minimum=0
        )
        self.friction_range = checks.factor_range("friction_range", friction_range)
        self.motor_gain_range = checks.factor_range("motor_gain_range", motor_gain_range)
        start_period = checks.integer("start_period (episodes)", start_period, minimum=1)
        fixed_start_fraction = checks.real(
            "fixed_start_fraction (a share of start draws)", fixed_start_fraction, minimum=0
        )
        if fixed_start_fraction > 1:
            raise ValueError(
                f"fixed_start_fraction={fixed_start_fraction} is a share of the start draws; "
                "use a value in [0, 1]"
            )
        d_max = checks.real("d_max", d_max, positive=True)
        v_max = checks.real("v_max", v_max, positive=True)
        stall_time = checks.real("stall_time", stall_time, minimum=0)
        if lateral_jitter > track.width / 2 - 0.8:
            raise ValueError(
                f"lateral_jitter={lateral_jitter} m would put the car into a wall of the "
                f"{track.width} m corridor; use at most {track.width / 2 - 0.8:.2f} m"
            )
        rewards = _reward_terms(
            goal_reward=goal_reward,
            collision_penalty=collision_penalty,
            checkpoint_reward=checkpoint_reward,
            recross_penalty=recross_penalty,
            backward_penalty=backward_penalty,
            time_penalty=time_penalty,
            stall_penalty=stall_penalty,
        )
        self.track = track
        self.dynamic_start = bool(dynamic_start)
        self.continuous = bool(continuous)
        self.start_period = int(start_period)
        self.fixed_start_fraction = float(fixed_start_fraction)
        self.lateral_jitter = float(lateral_jitter)
        self.yaw_jitter = float(yaw_jitter)
        self.d_max = float(d_max)
        self.v_max = float(v_max)
        self.rewards = rewards
        self.stall_time = stall_time
        self.control_timestep = _DEFAULT_CONTROL_TIMESTEP  # set by the task factory
        self.rules = Rules(self, [self.random])  # the task's rules, for this one car
        self.diagnostics: dict = {}

    @property
    def _cp_ahead(self) -> np.ndarray:
        """Unwrapped progress at which each checkpoint is passed, in passing order."""
        return self.rules.cp_ahead[0]

    # ------------------------------------------------------------------ episode start
    def initialize_episode(self, physics: Physics) -> None:
        rules = self.rules
        pose = rules.draw_start(0)
        physics.randomize(self.random, self.friction_range, self.motor_gain_range)
        physics.set_pose(*pose)
        rules.begin_episode(0, physics.time())
        super().initialize_episode(physics)  # runs after_step once, as dm_control does

    # ------------------------------------------------------------------ stepping
    def before_step(self, action, physics: Physics) -> None:
        if self.continuous:
            command = continuous_command(validate_continuous_action(action))
        else:  # a table row as a tuple: the single car's path reads Python floats
            command = ACTION_COMMANDS[validate_action(action)]  # type: ignore[assignment]
        physics.apply_action(command, self.control_timestep)

    def after_step(self, physics: Physics) -> None:
        """Advances progress, checkpoints and reward terms once per control step."""
        x, y, yaw = physics.pose()
        diverged, rules = physics.diverged, self.rules
        rules.after_step(physics.time(), x, y, physics.hit_wall, diverged, 0)
        self.diagnostics = rules.diagnostics(x, y, yaw, diverged, 0)

    # ------------------------------------------------------------------ dm_control hooks
    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """The paper's 10-float state S_t (eq. 4-8)."""
        return collections.OrderedDict(state=self.state(physics))

    def state(self, physics: Physics) -> np.ndarray:
        x, y, yaw = physics.pose()
        return self.rules.state(physics.ranges(), x, y, yaw, 0)

    def get_reward(self, physics: Physics) -> float:
        return float(self.rules.reward(0))

    def get_termination(self, physics: Physics):
        """Terminal (discount 0) on collision, stall, divergence or goal.

        The time limit (a truncation, discount 1) is dm_control's ``Environment``'s job.
        """
        if self.rules.terminal(physics.diverged, 0):
            return 0.0
        return None

    def observation_spec(self, physics):
        return collections.OrderedDict(
            state=specs.BoundedArray(
                (STATE_DIM,),
                np.float32,
                minimum=np.array([0.0] * (STATE_DIM - 1) + [-np.pi], np.float32),
                maximum=np.array([1.0] * (STATE_DIM - 1) + [np.pi], np.float32),
                name="state",
            )
        )

    def action_spec(self, physics):
        if self.continuous:
            return specs.BoundedArray(
                (2,), np.float32, CONTINUOUS_LOW, CONTINUOUS_HIGH, name="speed_steer"
            )
        return specs.DiscreteArray(len(ACTION_COMMANDS), dtype=np.int64, name="action")


def _reward_terms(stall_penalty: float | None, **terms: float) -> dict[str, float]:
    """The reward magnitudes checked (each a real number), ``stall_penalty`` defaulting to
    the ``collision_penalty``."""
    rewards = {name: checks.real(name, value) for name, value in terms.items()}
    stall_penalty = checks.optional_real("stall_penalty", stall_penalty)
    rewards["stall_penalty"] = (
        rewards["collision_penalty"] if stall_penalty is None else stall_penalty
    )
    return rewards
