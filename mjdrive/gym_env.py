"""Gymnasium ids for the mjdrive tasks and the thin dm_env -> Gymnasium conversion.

A hand-written converter instead of Shimmy's ``DmControlCompatibilityV0``: it returns the
paper's state as a flat ``Box(10,)`` (Shimmy gives a ``Dict``), reports the right
``render_fps`` (1 / control timestep), and puts the per-step diagnostics in ``info``.
``benchmarks/env_speed.py`` measures both.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from mjdrive import checks, suite

#: The cameras ``render()`` can use.
CAMERAS = ("chase", "top")
#: Registered ids with the paper's ``Discrete(7)`` action -> default task.
ENV_IDS = {
    "mjdrive/Track-v1": "fixed_start",
    "mjdrive/TrackFixedStart-v1": "fixed_start",
    "mjdrive/TrackDynamicStart-v1": "dynamic_start",
}
#: Registered ids with the continuous ``Box(2,)`` action ``(speed, steer)`` -> default
#: task (registered with ``continuous=True``; the versions follow the discrete ids').
CONTINUOUS_ENV_IDS = {
    "mjdrive/TrackContinuous-v1": "fixed_start",
    "mjdrive/TrackContinuousDynamicStart-v1": "dynamic_start",
}

#: Registered ids on procedural tracks with the paper's ``Discrete(7)`` action -> task.
PROCGEN_ENV_IDS = {
    "mjdrive/TrackProcgen-v1": "fixed_start",
    "mjdrive/TrackProcgenFixedStart-v1": "fixed_start",
    "mjdrive/TrackProcgenDynamicStart-v1": "dynamic_start",
}
#: Their twins with the continuous ``Box(2,)`` action ``(speed, steer)``.
PROCGEN_CONTINUOUS_ENV_IDS = {
    "mjdrive/TrackProcgenContinuous-v1": "fixed_start",
    "mjdrive/TrackProcgenContinuousDynamicStart-v1": "dynamic_start",
}


class TrackEnv(gymnasium.Env):
    """A ``track`` task as a Gymnasium env.

    Args:
        task: ``"fixed_start"`` or ``"dynamic_start"``.
        track: Shipped track name, centerline CSV path, or :class:`mjdrive.centerline.Track`.
        task_kwargs: Further task options (reward magnitudes, jitter, ``time_limit``...).
        environment_kwargs: Passed to ``dm_control.rl.control.Environment``.
        render_mode: ``None`` or ``"rgb_array"``.
        camera: ``"chase"`` or ``"top"``, for ``render()``.
        width: Frame width (pixels).
        height: Frame height (pixels).
        continuous: A ``Box(2,)`` action ``(speed, steer)`` in [-1, 1]^2 (the suite's
            ``continuous_<task>``; :func:`mjdrive.car.continuous_command`) instead of the
            paper's ``Discrete(7)``. A NaN, inf, out-of-range or wrongly shaped action raises
            ``ValueError`` (never clipped; wrap in ``gymnasium.wrappers.ClipAction`` to clip).

    Termination (dm_env discount 0): collision, goal, a stall (no new metre of forward
    progress for ``stall_time`` sim seconds, paid as ``stall_penalty`` in r_col) or physics
    divergence. Truncation: the time limit only. The full task (actions, state, reward terms,
    diagnostics in ``info``) is in docs/TASK.md.

    Version history:
        * v1: the current task. A wall contact is checked after every physics sub-step (a
          car could bounce off a wall within one control step unnoticed), and the car's
          skids sit 2 mm off the ground so the rangefinders stay level (rays flew over
          walls beyond 15 m when the car pitched). Results under -v0 are not comparable
          with v1, nor always with each other: -v0 changed twice under the same id.
        * v0: the first release (up to mjdrive 0.1.0); no longer registered, and
          ``gymnasium.make`` of a -v0 id raises ``DeprecatedEnv`` naming the -v1 id.

    The continuous ids (``TrackContinuous-v1``, ``TrackContinuousDynamicStart-v1``, new in
    0.2.0) share the discrete ids' version: the same physics, state, reward and ends.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        task: str = "fixed_start",
        track: Any = "paper",
        task_kwargs: dict | None = None,
        environment_kwargs: dict | None = None,
        render_mode: str | None = None,
        camera: str = "chase",
        width: int = 320,
        height: int = 240,
        continuous: bool = False,
    ):
        width, height = check_render_options(render_mode, camera, width, height)
        kwargs = checks.mapping("task_kwargs", task_kwargs)
        kwargs.setdefault("track", track)
        self._load("track", task, kwargs, environment_kwargs, continuous)
        self.render_mode = render_mode
        self.camera, self.width, self.height = camera, width, height

    def _load(self, domain: str, task, kwargs: dict, environment_kwargs, continuous) -> None:
        """Loads ``domain``'s ``task`` (``continuous_<task>`` when ``continuous``) and sets
        the spaces and ``render_fps`` from it."""
        if continuous and isinstance(task, str) and not task.startswith("continuous_"):
            task = f"continuous_{task}"
        self._env = suite.load(
            domain, task, task_kwargs=kwargs, environment_kwargs=environment_kwargs
        )
        self.task_name = task
        self._episode_over = False  # step() after the end needs a reset() first
        self.continuous = bool(self._env.task.continuous)
        spec = self._env.observation_spec()["state"]
        self.observation_space = spaces.Box(spec.minimum, spec.maximum, spec.shape, np.float32)
        action_spec = self._env.action_spec()
        if self.continuous:
            low = np.broadcast_to(action_spec.minimum, action_spec.shape)
            high = np.broadcast_to(action_spec.maximum, action_spec.shape)
            self.action_space = spaces.Box(low, high, action_spec.shape, action_spec.dtype)
        else:
            self.action_space = spaces.Discrete(action_spec.num_values)
        self.metadata = dict(self.metadata, render_fps=round(1.0 / self._env.control_timestep()))

    @property
    def dm_env(self):
        """The wrapped ``dm_control.rl.control.Environment``."""
        return self._env

    @property
    def physics(self):
        return self._env.physics

    @property
    def track(self):
        return self._env.task.track

    @property
    def task(self):
        """The dm_control ``Task`` (``task.diagnostics``, ``task.rewards``)."""
        return self._env.task

    @property
    def control_timestep(self) -> float:
        """Seconds of simulated time per step."""
        return float(self._env.control_timestep())

    def get_rng_state(self) -> dict:
        """The task's random state (start draws, jitter), episode counter and the start it
        holds (with ``start_period`` > 1 a start serves several episodes), for resume."""
        task = self._env.task
        return {"random": task.random.get_state(), **task.rules.start_state(0)}

    def set_rng_state(self, state: dict) -> None:
        """Restores :meth:`get_rng_state`, so a resumed run continues the start sequence.

        Raises:
            ValueError: ``state`` is not a :meth:`get_rng_state` dict (nothing is restored).
        """
        episodes = check_rng_state(state, "the env's state")
        task = self._env.task
        task.random.set_state(state["random"])
        # "start" is absent from states saved before mjdrive 0.2.0
        task.rules.set_start_state(0, episodes, state.get("start"))

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self._env.task.random.seed(seed)
        ts = self._env.reset()
        self._episode_over = False
        return ts.observation["state"], dict(self._env.task.diagnostics)

    def step(self, action):
        if not self.continuous and isinstance(action, np.ndarray) and action.shape == (1,):
            action = action[0]
        if self._episode_over:
            # dm_control would start a new episode here, silently, with a reward of None
            raise RuntimeError(
                "step() after the episode ended (terminated or truncated): call reset() "
                "before the next step"
            )
        ts = self._env.step(action)
        info = dict(self._env.task.diagnostics)
        last = ts.last()
        self._episode_over = last
        terminated = bool(last and ts.discount == 0.0)
        truncated = bool(last and not terminated)
        return ts.observation["state"], float(ts.reward), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            raise RuntimeError("render() needs render_mode='rgb_array' at gymnasium.make")
        from mjdrive.render import render_frame

        return render_frame(
            self._env.physics, camera=self.camera, width=self.width, height=self.height
        )


def check_render_options(render_mode, camera, width, height) -> tuple[int, int]:
    """Checks the rendering kwargs of an env; returns ``(width, height)``.

    Raises:
        ValueError: naming the bad one and what it takes.
    """
    if render_mode is not None and render_mode != "rgb_array":
        raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
    checks.choice("camera", camera, CAMERAS)
    width = checks.integer("width (pixels)", width, minimum=1)
    height = checks.integer("height (pixels)", height, minimum=1)
    return width, height


def check_rng_state(state, what: str) -> int | None:
    """Checks one ``get_rng_state()`` dict (``random``: a ``np.random.RandomState`` state,
    ``episodes``: an int >= 0 or ``None``, ``start``: the held start, optional); returns
    ``episodes``.

    Raises:
        ValueError: naming ``what`` and what is wrong with it.
    """
    if not isinstance(state, dict) or "random" not in state:
        raise ValueError(
            f"{what} must be a dict from get_rng_state() with keys 'random' and 'episodes', "
            f"got {type(state).__name__}"
            + (f" with keys {sorted(map(str, state))}" if isinstance(state, dict) else "")
        )
    try:
        np.random.RandomState().set_state(state["random"])
    except (TypeError, ValueError, IndexError) as exc:
        raise ValueError(
            f"{what}['random'] is not a numpy RandomState state (RandomState.get_state()): {exc}"
        ) from None
    start = state.get("start")
    if start is not None and not (
        isinstance(start, (list, tuple))
        and len(start) == 4
        and all(isinstance(v, numbers.Real) and math.isfinite(v) for v in start)
    ):
        raise ValueError(
            f"{what}['start'] must be 4 finite numbers (arc length, x, y, yaw), got {start!r}"
        )
    episodes = state.get("episodes")
    if episodes is None:
        return None
    if isinstance(episodes, bool) or not isinstance(episodes, numbers.Integral) or episodes < 0:
        raise ValueError(f"{what}['episodes'] must be an int >= 0 or None, got {episodes!r}")
    return int(episodes)


def register_envs() -> None:
    """Registers the mjdrive ids with Gymnasium (idempotent; runs on ``import mjdrive``)."""
    # gymnasium.make_vec(env_id, num_envs=N, vectorization_mode="vector_entry_point",
    # num_threads=T): N cars in one threaded, batched env (mjdrive.vector), discrete or
    # continuous actions alike.
    vector = "mjdrive.vector:TrackVectorEnv"
    ids: list[tuple[str, dict[str, Any], str | None]]
    ids = [(i, {"task": t}, vector) for i, t in ENV_IDS.items()]
    ids += [(i, {"task": t, "continuous": True}, vector) for i, t in CONTINUOUS_ENV_IDS.items()]
    entry = "mjdrive.gym_env:TrackEnv"
    entries = [(*spec, entry) for spec in ids]
    # Procedural tracks (mjdrive.procgen_env): make_vec gives a ProcgenVectorEnv, each car
    # on its own generated tracks.
    procgen, procgen_vector = (
        "mjdrive.procgen_env:ProcgenTrackEnv",
        "mjdrive.vector:ProcgenVectorEnv",
    )
    entries += [(i, {"task": t}, procgen_vector, procgen) for i, t in PROCGEN_ENV_IDS.items()]
    entries += [
        (i, {"task": t, "continuous": True}, procgen_vector, procgen)
        for i, t in PROCGEN_CONTINUOUS_ENV_IDS.items()
    ]
    for env_id, kwargs, vector_entry_point, entry_point in entries:
        if env_id in gymnasium.registry:
            continue
        gymnasium.register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=vector_entry_point,
            kwargs=kwargs,
            disable_env_checker=False,
        )
