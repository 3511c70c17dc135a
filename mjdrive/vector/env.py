"""``TrackVectorEnv``: N cars of a ``track`` task as one Gymnasium ``VectorEnv``."""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium
import numpy as np
from dm_control.rl import control
from gymnasium import spaces
from gymnasium.vector import AutoresetMode

from mjdrive import suite
from mjdrive.car import (
    ACTION_TABLE,
    CONTINUOUS_HIGH,
    CONTINUOUS_LOW,
    N_ACTIONS,
    STATE_DIM,
    continuous_command,
    validate_continuous_action,
    wheel_targets_batch,
)
from mjdrive.rules import DIAGNOSTICS, Rules
from mjdrive.start_focus import DEFAULT_LEAD, DEFAULT_SPREAD
from mjdrive.vector import arguments
from mjdrive.vector.batch_physics import BatchPhysics


class TrackVectorEnv(gymnasium.vector.VectorEnv):
    """N cars, each its own ``MjData``, on one track, stepped by a pool of threads.

    The batched twin of ``gymnasium.make("mjdrive/Track-v1", ...)``: each car runs exactly
    the single env's task (see docs/TASK.md), and the same seeds and actions give **bit-
    identical** observations, rewards, terminations, truncations and infos as N single
    ``mjdrive.gym_env.TrackEnv`` (car i seeded ``seed + i``) in a ``SyncVectorEnv`` with
    ``autoreset_mode=SAME_STEP``, for any ``num_threads`` (tests/test_vector.py checks it).

    Autoreset mode: **SAME_STEP** (``metadata["autoreset_mode"]``). When a car's episode
    ends, it is reset within the same ``step()``: the returned observation (and the
    top-level ``info``) of that car is its new episode's first; the ending step's
    observation and info are in ``info["final_obs"]`` (object array, ``None`` for cars that
    did not end) and ``info["final_info"]`` (dict of arrays), with the masks
    ``info["_final_obs"]`` and ``info["_final_info"]``. Those keys are present only on steps
    where some episode ended.

    Threads: ``num_threads`` threads step the cars (the calling thread and
    ``num_threads - 1`` workers). Each car has its own copy of the model, whose wall slots
    follow that car (``mjdrive.suite.walls``; without the pool, as with ``range_noise``, each
    thread has one, because the rangefinder switch is a model flag: see
    ``mjdrive/vector/batch_physics.py``). Task logic runs in numpy over all cars on the
    calling thread.

    Args:
        num_envs: Number of cars N (>= 1).
        task: ``"fixed_start"`` or ``"dynamic_start"``.
        track: Shipped track name, centerline CSV path, or :class:`mjdrive.centerline.Track`.
        task_kwargs: As ``TrackEnv``'s (reward magnitudes, jitter, ``start_period``,
            ``time_limit``, ``control_timestep``, ``stall_time``, ``range_noise``,
            ``friction_range``, ``motor_gain_range`` ...). ``random``: an int seeds car i
            with ``random + i`` (``None``: unseeded until ``reset(seed=...)``).
        environment_kwargs: As ``TrackEnv``'s (``time_limit``, ``control_timestep``).
        num_threads: Threads that step the cars; default one per CPU core this process
            may use, at most N (a larger value is cut to N).
        render_mode: ``None`` or ``"rgb_array"``.
        render_env_index: The car :meth:`render` shows (an attribute; change it any time).
        camera: ``"chase"`` or ``"top"``, for :meth:`render`.
        width: Frame width (pixels).
        height: Frame height (pixels).

    Domain randomisation (``friction_range``, ``motor_gain_range``) writes the model every
    episode, so with it each car gets its own model copy too.

    ``info`` (every step and reset): the single env's keys (``arc_length``, ``distance``,
    ``checkpoint``, ``collision``, ``goal``, ``r_goal`` ... ``r_time``; docs/TASK.md) as
    ``(N,)`` arrays, each with its ``_key`` mask (all True; one shared read-only array).
    """

    metadata = {
        "render_modes": ["rgb_array"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.SAME_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        task: str = "fixed_start",
        track: Any = "paper",
        task_kwargs: dict | None = None,
        environment_kwargs: dict | None = None,
        num_threads: int | None = None,
        render_mode: str | None = None,
        render_env_index: int = 0,
        camera: str = "chase",
        width: int = 320,
        height: int = 240,
        continuous: bool = False,
    ):
        n = arguments.check_count("num_envs", num_envs, "the number of cars")
        if continuous and isinstance(task, str) and not task.startswith("continuous_"):
            task = f"continuous_{task}"
        if num_threads is None:
            threads = min(arguments.cpu_count(), n)
        else:
            threads = arguments.check_count("num_threads", num_threads, "threads stepping cars")
            threads = min(threads, n)
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        kwargs = dict(task_kwargs or {})
        kwargs.setdefault("track", track)
        seed = kwargs.pop("random", None)
        if seed is not None and (isinstance(seed, bool) or not isinstance(seed, numbers.Integral)):
            raise ValueError(
                f"task_kwargs['random'] must be None or an int (car i is seeded with "
                f"random + i), got {type(seed).__name__}; or pass reset(seed=...)"
            )
        # A single env validates every option and holds the settings and the model.
        single = suite.load(
            "track", task, task_kwargs=kwargs, environment_kwargs=environment_kwargs
        )
        single_task, physics = single.task, single.physics
        self.continuous = bool(single_task.continuous)
        n_sub = control.compute_n_steps(single_task.control_timestep, physics.timestep())
        # dm_control's own step limit (control.Environment), counted per car.
        self._step_limit = single_task.time_limit / (physics.timestep() * n_sub)
        self._dt = single_task.control_timestep
        self._randomized = bool(single_task.friction_range or single_task.motor_gain_range)
        self.physics = BatchPhysics(
            physics.model.ptr, n, threads, n_sub, self._randomized, physics.wall_grid
        )
        randoms = [np.random.RandomState(None if seed is None else int(seed) + i) for i in range(n)]
        self.task = Rules(single_task, randoms)

        self.num_envs = n
        self.task_name = task
        self.render_mode = render_mode
        self.render_env_index = render_env_index
        self.camera, self.width, self.height = camera, int(width), int(height)
        spec = single.observation_spec()["state"]
        self.single_observation_space = spaces.Box(
            spec.minimum, spec.maximum, (STATE_DIM,), np.float32
        )
        if self.continuous:
            self.single_action_space = spaces.Box(CONTINUOUS_LOW, CONTINUOUS_HIGH, (2,), np.float32)
        else:
            self.single_action_space = spaces.Discrete(N_ACTIONS)
        self.observation_space = gymnasium.vector.utils.batch_space(
            self.single_observation_space, n
        )
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, n)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self._dt))
        self._steps = np.zeros(n, dtype=np.int64)
        self._obs = np.zeros((n, STATE_DIM), dtype=np.float32)
        self._started = False
        self._all = np.ones(n, dtype=bool)
        self._all.flags.writeable = False

    # ------------------------------------------------------------------ properties
    @property
    def num_threads(self) -> int:
        """Threads that step the cars (the calling thread included)."""
        return self.physics.num_threads

    @property
    def track(self):
        return self.task.track

    @property
    def control_timestep(self) -> float:
        """Seconds of simulated time per step."""
        return float(self._dt)

    # ------------------------------------------------------------------ actions
    def drive_commands(self, actions) -> np.ndarray:
        """The one place actions become drive commands: ``(N, 3)`` rows of ``(forward speed
        m/s, curvature 1/m, yaw rate rad/s)`` for ``mjdrive.car.wheel_targets_batch``.

        Override it (and ``single_action_space``/``action_space``) for another action space;
        the drive controller and everything after it stay as they are.

        Raises:
            ValueError: not one action in 0..6 per car (or, for the continuous task, not one
                finite ``(speed, steer)`` pair in [-1, 1]^2 per car).
        """
        if self.continuous:
            batch = validate_continuous_action(actions, batched=True)
            if batch.shape != (self.num_envs, 2):
                raise ValueError(
                    f"actions must be an array of shape ({self.num_envs}, 2), one (speed, "
                    f"steer) pair per car, got shape {batch.shape}"
                )
            return continuous_command(batch)
        return ACTION_TABLE[arguments.discrete_actions(actions, self.num_envs)]

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Resets every car (or those of ``options["reset_mask"]``, a bool ``(N,)`` array).

        Args:
            seed: ``None`` (each car's random stream goes on), an int (car i gets
                ``seed + i``) or a list of N ints or ``None``.
            options: Only ``reset_mask`` is read.

        Returns:
            ``(obs (N, 10) float32, info)``; with a mask, the other cars' rows of ``obs``
            are their current observations and their ``info`` masks are False.
        """
        n = self.num_envs
        seeds = arguments.seeds(seed, n)
        mask = self._all
        if options and "reset_mask" in options:
            mask = arguments.reset_mask(options, n, self._started)
        rows = np.flatnonzero(mask)
        self.physics.paused[rows] = False
        for i in rows:
            if seeds[i] is not None:
                self.task.random[i].seed(seeds[i])
        obs_rows, diag = self._reset_cars(rows)
        self._obs[rows] = obs_rows
        self._started = True
        if mask is self._all:
            return self._obs.copy(), self._info(diag, self._all)
        full = {}
        for key, value in diag.items():
            full[key] = np.zeros(n, dtype=value.dtype)
            full[key][rows] = value
        return self._obs.copy(), self._info(full, mask.copy())

    def step(self, actions):
        """Steps every car; ended episodes reset in the same step (SAME_STEP).

        Args:
            actions: ``(N,)`` ints in 0..6 (a ``MultiDiscrete`` sample).

        Returns:
            ``(obs (N, 10) float32, rewards (N,) float64, terminated (N,) bool,
            truncated (N,) bool, info)``.
        """
        if self.closed:
            raise RuntimeError("step() on a closed TrackVectorEnv")
        if not self._started:
            raise RuntimeError("call reset() before step()")
        commands = self.drive_commands(actions)
        ph, task = self.physics, self.task
        ph.ctrl[:] = wheel_targets_batch(
            commands, ph.forward_speed(), self._dt, ph.half_track, ph.wheel_radius,
            ph.top_wheel_speed,
        )  # fmt: skip
        ph.step()
        task.after_step(ph.time, ph.x, ph.y, ph.hit_wall, ph.diverged)
        obs = task.state(ph.ranges.copy(), ph.x, ph.y, ph.yaw)
        reward = task.reward()
        self._steps += 1
        truncated = self._steps >= self._step_limit
        terminated = task.terminal(ph.diverged) & ~truncated
        diag = task.diagnostics(ph.x, ph.y, ph.yaw, ph.diverged)
        ended = terminated | truncated
        final = None
        if ended.any():
            rows = np.flatnonzero(ended)
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in rows:
                final_obs[i] = obs[i].copy()
            final_diag = {}
            for key, value in diag.items():
                final_diag[key] = np.zeros_like(value)
                final_diag[key][rows] = value[rows]
            obs_rows, reset_diag = self._reset_cars(rows)
            obs[rows] = obs_rows
            for key, value in reset_diag.items():
                diag[key][rows] = value
            final = (final_obs, self._info(final_diag, ended.copy()), ended)
        self._obs[:] = obs
        info = self._info(diag, self._all)
        if final is not None:
            info["final_obs"], info["final_info"], mask = final
            info["_final_obs"], info["_final_info"] = mask, mask.copy()
        return obs, reward, terminated, truncated, info

    def pause(self, mask) -> None:
        """Stops simulating the cars of ``mask`` (a bool ``(N,)`` array) until a
        :meth:`reset` resets them.

        For drivers that want one episode per car, such as
        :func:`mjdrive.evaluation.evaluate_batch`: a car whose episode has ended would
        otherwise keep costing physics until the last one ends. A paused car stands still, and
        its rows of what :meth:`step` returns mean nothing; the other cars are stepped exactly
        as without the pause (the cars are independent).

        Raises:
            ValueError: ``mask`` is not a bool array of shape ``(N,)``.
        """
        mask = np.asarray(mask)
        if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
            raise ValueError(
                f"pause() takes a bool array of shape ({self.num_envs},), got {mask!r}"
            )
        self.physics.paused |= mask

    def set_start_focus(self, arcs, share, lead=DEFAULT_LEAD, spread=DEFAULT_SPREAD) -> None:
        """Moves a share of the cars' later dynamic start draws just before ``arcs``
        (:mod:`mjdrive.start_focus`); not in :meth:`get_rng_state` (a resume sets it again)."""
        self.task.set_start_focus(arcs, share, lead, spread)

    def render(self):
        """The frame of car :attr:`render_env_index` (``(height, width, 3)`` uint8).

        Raises:
            RuntimeError: ``render_mode`` is not ``"rgb_array"``.
            ValueError: ``render_env_index`` is not a car index.
        """
        if self.render_mode != "rgb_array":
            raise RuntimeError("render() needs render_mode='rgb_array' at construction")
        i = arguments.car_index(self.render_env_index, self.num_envs)
        from mjdrive.render import render_frame

        return render_frame(
            self.physics.model_and_data(i), camera=self.camera, width=self.width,
            height=self.height,
        )  # fmt: skip

    def close_extras(self, **kwargs) -> None:
        """Stops the worker threads."""
        self.physics.close()

    def __del__(self):
        # The workers hold the physics, not the env: without this, an env dropped unclosed
        # would leave its threads waiting forever.
        if not getattr(self, "closed", True) and hasattr(self, "physics"):
            try:
                self.physics.close(wait=False)
            except Exception:  # noqa: BLE001 - nothing to do about it at interpreter exit
                pass

    # ------------------------------------------------------------------ resume support
    def get_rng_state(self) -> list[dict]:
        """Each car's random state, episode counter and held start (as
        ``TrackEnv.get_rng_state``)."""
        t = self.task
        return [
            {"random": t.random[i].get_state(), **t.start_state(i)} for i in range(self.num_envs)
        ]

    def set_rng_state(self, states: list[dict]) -> None:
        """Restores :meth:`get_rng_state`.

        Raises:
            ValueError: ``states`` is not a list of one :meth:`get_rng_state` entry per car
                (nothing is restored then).
        """
        from mjdrive.gym_env import check_rng_state

        if not isinstance(states, (list, tuple)) or len(states) != self.num_envs:
            got = f"{len(states)}" if isinstance(states, (list, tuple)) else type(states).__name__
            raise ValueError(f"expected a list of {self.num_envs} car states, got {got}")
        episodes = [check_rng_state(s, f"car {i}'s state") for i, s in enumerate(states)]
        for i, state in enumerate(states):
            self.task.random[i].set_state(state["random"])
            # "start" is absent from states saved before 0.2.0
            self.task.set_start_state(i, episodes[i], state.get("start"))

    # ------------------------------------------------------------------ internals
    def _reset_cars(self, rows: np.ndarray) -> tuple[np.ndarray, dict]:
        """Starts a new episode of every car in ``rows`` (``control.Environment.reset``)."""
        ph, task = self.physics, self.task
        for i in rows:
            ph.begin_reset(i)
            pose = task.draw_start(i)
            if self._randomized:
                ph.randomize(i, task.random[i], task.friction_range, task.motor_gain_range)
            ph.set_pose(i, *pose)
            ph.end_reset(i)
            task.begin_episode(i, float(ph.time[i]))
        self._steps[rows] = 0
        ph.refresh_rows(rows)
        # dm_control's Task.initialize_episode ends with after_step
        x, y = ph.x[rows], ph.y[rows]
        task.after_step(ph.time[rows], x, y, ph.hit_wall[rows], ph.diverged[rows], rows)
        yaw = ph.yaw[rows]
        return task.state(ph.ranges[rows], x, y, yaw, rows), task.diagnostics(
            x, y, yaw, ph.diverged[rows], rows
        )

    def _info(self, diag: dict, mask: np.ndarray) -> dict:
        info = {}
        for key in DIAGNOSTICS:
            info[key], info["_" + key] = diag[key], mask
        return info
