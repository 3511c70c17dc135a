"""Property-based tests (Hypothesis) of the env's inputs: actions, and every constructor kwarg.

- Random valid action sequences (as int, numpy int, integral float or shape-(1,) array), from
  random seeds, on the fixed and the dynamic start, with random valid task options (jitter,
  domain randomisation, range noise, rewards, time step) never crash the env and keep every
  observation finite and inside ``observation_space`` (and every reward finite).
- An invalid action, or a kwarg of a wrong type or value to ``mjdrive.suite.load``,
  ``gymnasium.make`` or ``TrackTask``, raises ValueError/TypeError whose message names the
  argument, before MuJoCo sees it. (A non-string ``render_mode`` is left out: gymnasium.make
  itself fails on it with an AttributeError before our env is built.)

Example counts: 25 action sequences of 30 to 150 steps on each of two shared envs, 15 random
task configurations of 60 steps each, 150 invalid actions, 300 wrong kwargs. Steps run MuJoCo,
so ``deadline=None``.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import mjdrive  # noqa: F401  (registers the ids)
from mjdrive import suite
from mjdrive.car import N_ACTIONS
from mjdrive.centerline import load_track
from mjdrive.gym_env import TrackEnv
from mjdrive.suite.track import TrackTask

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow])

valid_action = st.one_of(
    st.integers(0, N_ACTIONS - 1),
    st.integers(0, N_ACTIONS - 1).map(np.int64),
    st.integers(0, N_ACTIONS - 1).map(float),
    st.integers(0, N_ACTIONS - 1).map(lambda a: np.array([a])),
)


@pytest.fixture(scope="module")
def envs():
    made = {task: TrackEnv(task, "oval") for task in ("fixed_start", "dynamic_start")}
    yield made
    for env in made.values():
        env.close()


def _drive(env, seed: int, actions: list) -> int:
    """Reset with ``seed``, step through ``actions`` (resetting at episode ends); checks every
    observation and reward. Returns the number of episodes ended."""
    space = env.observation_space
    obs, _ = env.reset(seed=seed)
    assert space.contains(obs), obs
    ended = 0
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(a)
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs)), obs
        assert space.contains(obs), (obs, space)
        assert math.isfinite(reward) and isinstance(terminated, bool)
        assert all(math.isfinite(v) for v in info.values() if isinstance(v, float))
        if terminated or truncated:
            ended += 1
            obs, _ = env.reset()
            assert space.contains(obs)
    return ended


@settings(max_examples=25, **SETTINGS)
@given(seed=st.integers(0, 2**31 - 1), actions=st.lists(valid_action, min_size=30, max_size=150))
def test_valid_actions_fixed_start(envs, seed, actions):
    _drive(envs["fixed_start"], seed, actions)


@settings(max_examples=25, **SETTINGS)
@given(
    seed=st.integers(0, 2**31 - 1),
    actions=st.lists(valid_action, min_size=30, max_size=150)
    | st.lists(st.just(0), min_size=30, max_size=150),
)
def test_valid_actions_dynamic_start(envs, seed, actions):
    _drive(envs["dynamic_start"], seed, actions)


pair = st.tuples(st.floats(0.3, 1.0), st.floats(1.0, 2.0))
task_options = st.fixed_dictionaries(
    {},
    optional={
        "lateral_jitter": st.floats(0, 1.2),
        "yaw_jitter": st.floats(0, 0.6),
        "range_noise": st.floats(0, 2.0),
        "friction_range": pair,
        "motor_gain_range": pair,
        "start_period": st.integers(1, 5),
        "d_max": st.floats(1, 40),
        "v_max": st.floats(1, 40),
        "goal_reward": st.floats(-1e3, 1e3),
        "collision_penalty": st.floats(-1e3, 1e3),
        "time_penalty": st.floats(-1, 1),
        "stall_time": st.floats(0, 10),
        "control_timestep": st.sampled_from([0.02, 0.06, 0.1, 0.2]),
        "time_limit": st.floats(1, 100),
    },
)


@settings(max_examples=15, **SETTINGS)
@given(
    task=st.sampled_from(["fixed_start", "dynamic_start"]),
    options=task_options,
    seed=st.integers(0, 2**32 - 1),
    actions=st.lists(valid_action, min_size=60, max_size=60),
)
def test_valid_task_options_keep_observations_in_bounds(task, options, seed, actions):
    env = TrackEnv(task, "oval", task_kwargs={**options, "random": seed})
    try:
        _drive(env, seed % 1000, actions)
    finally:
        env.close()


invalid_action = st.one_of(
    st.integers().filter(lambda a: not 0 <= a < N_ACTIONS),
    st.floats().filter(lambda a: not (math.isfinite(a) and a.is_integer() and 0 <= a < N_ACTIONS)),
    st.text(max_size=3),
    st.none(),
    st.booleans(),
    st.complex_numbers(),
    st.lists(st.integers(0, 6), min_size=2, max_size=3),
    st.lists(st.integers(0, 6), min_size=1, max_size=3).map(lambda v: np.array([v])),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
)


@settings(max_examples=150, **SETTINGS)
@given(action=invalid_action)
def test_invalid_actions_raise_naming_the_action(envs, action):
    env = envs["dynamic_start"]
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


# --- wrong kwargs -------------------------------------------------------------------------
numbers_ = st.one_of(st.floats(-10, 10), st.integers(-10, 10))
garbage = st.one_of(
    st.text(max_size=4),
    st.none(),
    st.booleans(),
    st.complex_numbers(),
    st.lists(numbers_, max_size=3),
    st.dictionaries(st.text(max_size=2), numbers_, max_size=2),
    st.just(object()),
    st.just(float("nan")),
    st.just(float("inf")),
)
# per argument: values that are wrong for it (types, and some values)
not_positive = st.one_of(
    garbage.filter(lambda v: v is not None), st.floats(max_value=0), st.integers(max_value=0)
)
not_nonneg = st.one_of(
    garbage.filter(lambda v: v is not None), st.floats(max_value=-1e-9), st.integers(max_value=-1)
)
not_finite_number = garbage.filter(lambda v: v is not None)
not_pair = st.one_of(
    garbage.filter(
        lambda v: (
            v is not None
            and not (isinstance(v, list) and len(v) == 2 and all(0 < x for x in v) and v[0] <= v[1])
        )
    ),
    st.tuples(st.floats(1.1, 2), st.floats(0.1, 1.0)),
)
TASK_ARGS = {
    "lateral_jitter": not_nonneg,
    "yaw_jitter": not_nonneg,
    "range_noise": not_nonneg,
    "stall_time": not_nonneg,
    "friction_range": not_pair,
    "motor_gain_range": not_pair,
    "start_period": st.one_of(garbage, st.integers(max_value=0), st.floats(1, 3)),
    "d_max": not_positive,
    "v_max": not_positive,
    "goal_reward": not_finite_number,
    "collision_penalty": not_finite_number,
    "checkpoint_reward": not_finite_number,
    "recross_penalty": not_finite_number,
    "backward_penalty": not_finite_number,
    "time_penalty": not_finite_number,
    "stall_penalty": not_finite_number,
    "random": st.one_of(
        garbage.filter(lambda v: v is not None), st.integers(max_value=-1), st.floats(0, 10)
    ),
}
FACTORY_ARGS = {
    "time_limit": not_positive.filter(lambda v: v is not None),
    "control_timestep": st.one_of(not_positive, st.sampled_from([0.03, 0.05, 0.011])),
    "track": st.one_of(
        st.integers(),
        st.none(),
        st.lists(numbers_, max_size=2),
        st.text(alphabet="abcxyz", min_size=1, max_size=6),
    ),
    "environment_kwargs": st.one_of(
        st.text(min_size=1, max_size=3), st.integers(), st.lists(numbers_, min_size=1, max_size=2)
    ),
}
GYM_ARGS = {
    "camera": st.one_of(garbage, st.text(alphabet="abc", max_size=5)),
    "width": st.one_of(garbage, st.integers(max_value=0), st.floats(1, 100)),
    "height": st.one_of(garbage, st.integers(max_value=0), st.floats(1, 100)),
    # strings only: gymnasium.make itself calls render_mode.endswith() before the env exists
    "render_mode": st.text(alphabet="abcdhumn_", min_size=1, max_size=6),
    "task_kwargs": st.one_of(
        st.text(min_size=1, max_size=3), st.integers(), st.lists(numbers_, min_size=1, max_size=2)
    ),
    "task": st.one_of(st.text(max_size=6), st.integers(), st.lists(st.integers(), max_size=2)),
}
#: the word the message must contain for each argument
NAMED = {
    "track": "track",
    "task": "task",
    "environment_kwargs": "environment_kwargs",
    "render_mode": "render_mode",
}


def _raises_naming(name: str, build) -> None:
    with pytest.raises((ValueError, TypeError)) as info:
        env = build()
        env.close()
    assert NAMED.get(name, name) in str(info.value), (name, str(info.value))


@settings(max_examples=120, **SETTINGS)
@given(data=st.data(), name=st.sampled_from(sorted(TASK_ARGS) + sorted(FACTORY_ARGS)))
def test_suite_load_wrong_kwarg_named(data, name):
    value = data.draw((TASK_ARGS | FACTORY_ARGS)[name], label=name)
    if name == "environment_kwargs":
        _raises_naming(
            name,
            lambda: suite.load("track", "fixed_start", {"track": "oval"}, environment_kwargs=value),
        )
    else:
        _raises_naming(
            name, lambda: suite.load("track", "dynamic_start", {"track": "oval", name: value})
        )


@settings(max_examples=60, **SETTINGS)
@given(data=st.data(), name=st.sampled_from(sorted(TASK_ARGS)))
def test_track_task_wrong_kwarg_named(data, name):
    value = data.draw(TASK_ARGS[name], label=name)
    track = load_track("oval")
    with pytest.raises((ValueError, TypeError)) as info:
        TrackTask(track, dynamic_start=True, **{name: value})
    assert name in str(info.value), str(info.value)


@pytest.mark.filterwarnings("ignore:.*render_mode.*:UserWarning")
@settings(max_examples=80, **SETTINGS)
@given(data=st.data(), name=st.sampled_from(sorted(GYM_ARGS) + ["track", "d_max"]))
def test_gymnasium_make_wrong_kwarg_named(data, name):
    if name == "d_max":  # a task option through task_kwargs
        value = data.draw(TASK_ARGS["d_max"], label=name)
        _raises_naming(
            name,
            lambda: gymnasium.make("mjdrive/Track-v1", track="oval", task_kwargs={"d_max": value}),
        )
        return
    value = data.draw((GYM_ARGS | FACTORY_ARGS)[name], label=name)
    kwargs = {"track": "oval", name: value}
    _raises_naming(name, lambda: gymnasium.make("mjdrive/Track-v1", **kwargs))


@settings(max_examples=40, **SETTINGS)
@given(domain=st.one_of(garbage, st.text(max_size=5)), task=st.one_of(garbage, st.text(max_size=5)))
def test_suite_load_wrong_names(domain, task):
    with pytest.raises(ValueError, match="unknown (domain|task)"):
        suite.load(domain, task if domain == "track" else "fixed_start")


def test_rays_stay_at_most_one_for_any_d_max():
    """Found by the property above: a miss reads d_max, and d_max * (1 / d_max) rounded to
    1.0000001 in float32 for d_max = 30.40971856755649."""
    env = TrackEnv("fixed_start", "oval", task_kwargs={"d_max": 30.40971856755649})
    obs, _ = env.reset(seed=6)
    assert obs[:8].max() == 1.0 and env.observation_space.contains(obs)
