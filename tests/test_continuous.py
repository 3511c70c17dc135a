"""The continuous action: ids, spaces, the box -> command map, bad actions, determinism."""

import gymnasium
import numpy as np
import pytest
from conftest import require_module
from dm_env import specs
from gymnasium.utils.env_checker import check_env

import mjdrive  # noqa: F401  (registers the ids)
from mjdrive import suite
from mjdrive.car import (
    ACTION_NAMES,
    ACTION_TABLE,
    DISCRETE_AS_CONTINUOUS,
    continuous_command,
    validate_continuous_action,
)
from mjdrive.gym_env import CONTINUOUS_ENV_IDS, ENV_IDS


def _make(env_id="mjdrive/TrackContinuous-v1", **kw):
    kw.setdefault("track", "oval")
    return gymnasium.make(env_id, **kw)


@pytest.mark.parametrize("env_id", sorted(CONTINUOUS_ENV_IDS))
def test_continuous_ids_pass_both_env_checkers(env_id):
    env = _make(env_id)
    assert env.action_space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    assert env.observation_space.shape == (10,)
    check_env(env.unwrapped, skip_render_check=True)
    sb3 = require_module("stable_baselines3.common.env_checker", "bench")
    sb3.check_env(env.unwrapped, warn=True)


def test_ids_and_task_kwarg():
    assert set(CONTINUOUS_ENV_IDS) <= set(gymnasium.registry)
    assert not set(CONTINUOUS_ENV_IDS) & set(ENV_IDS)
    assert _make().unwrapped.task_name == "continuous_fixed_start"
    env = _make(task="dynamic_start")
    assert env.unwrapped.task_name == "continuous_dynamic_start"
    assert env.unwrapped.task.dynamic_start and env.unwrapped.continuous
    assert _make("mjdrive/TrackContinuousDynamicStart-v1").unwrapped.task.dynamic_start
    # the discrete id with continuous=True is the same env
    assert _make("mjdrive/Track-v1", continuous=True).action_space.shape == (2,)


def test_suite_tasks_have_a_bounded_array_action():
    assert {("track", "continuous_fixed_start"), ("track", "continuous_dynamic_start")} <= set(
        suite.ALL_TASKS
    )
    env = suite.load("track", "continuous_dynamic_start", task_kwargs={"track": "oval"})
    spec = env.action_spec()
    assert isinstance(spec, specs.BoundedArray) and not isinstance(spec, specs.DiscreteArray)
    assert spec.shape == (2,) and spec.dtype == np.float32
    assert np.all(spec.minimum == -1.0) and np.all(spec.maximum == 1.0)
    env.reset()
    ts = env.step(np.array([1.0, 0.0], np.float32))
    assert ts.observation["state"].shape == (10,)
    with pytest.raises(ValueError, match=r"\[-1, 1\]\^2"):
        env.step([2.0, 0.0])


@pytest.mark.parametrize(
    "action, command",
    [
        # the documented corners and centre (docs: the continuous action's table)
        ((1.0, 1.0), (20.0, 1 / 3, 0.0)),
        ((1.0, -1.0), (20.0, -1 / 3, 0.0)),
        ((-1.0, 1.0), (-3.0, 1 / 3, 0.0)),
        ((-1.0, -1.0), (-3.0, -1 / 3, 0.0)),
        ((0.0, 0.0), (0.0, 0.0, 0.0)),
        # edge midpoints and a blend point
        ((0.0, 1.0), (0.0, 0.0, 1.5)),
        ((0.0, -1.0), (0.0, 0.0, -1.5)),
        ((0.5, 0.0), (10.0, 0.0, 0.0)),
        ((-0.5, 1.0), (-1.5, 1 / 6, 0.75)),
    ],
)
def test_command_at_the_corners_and_centre(action, command):
    got = continuous_command(np.array(action, np.float32))
    assert got.shape == (3,)
    np.testing.assert_allclose(got, command, rtol=0, atol=1e-12)


def test_every_discrete_action_is_a_point_of_the_box():
    names = dict(zip(ACTION_NAMES, DISCRETE_AS_CONTINUOUS.tolist(), strict=True))
    assert names["straight"] == [1, 0] and names["brake"] == [0, 0]
    assert names["turn_left"] == [0, 1] and names["reverse"] == [-1, 0]
    for point, row in zip(DISCRETE_AS_CONTINUOUS, ACTION_TABLE, strict=True):
        assert np.array_equal(continuous_command(point), row)


def test_the_map_is_continuous_and_batched():
    rng = np.random.default_rng(0)
    batch = rng.uniform(-1, 1, size=(200, 2))
    out = continuous_command(batch)
    assert out.shape == (200, 3)
    assert np.array_equal(out, np.array([continuous_command(a) for a in batch]))
    # no jump across the speed kink at 0 nor the blend speed (3 m/s = a[0] 0.15 or -1)
    for a0 in (0.0, 0.15, -1.0 + 1e-9):
        lo = continuous_command([max(a0 - 1e-7, -1.0), 0.7])
        hi = continuous_command([min(a0 + 1e-7, 1.0), 0.7])
        assert np.abs(hi - lo).max() < 1e-5
    # the speed command rises with a[0]; steer's sign is the turn's sign
    speeds = continuous_command(np.c_[np.linspace(-1, 1, 41), np.zeros(41)])[:, 0]
    assert np.all(np.diff(speeds) > 0)
    turn = continuous_command(np.c_[rng.uniform(-1, 1, 50), rng.uniform(0.01, 1, 50)])
    assert np.all(turn[:, 1] + turn[:, 2] > 0)


def test_continuous_actions_drive_like_their_discrete_twins():
    """The same controller: box points of the discrete actions give identical trajectories."""
    seq = [0] * 8 + [2] * 3 + [1] * 6 + [4] * 4 + [5] * 2 + [6] * 4 + [3] * 3 + [0] * 5
    disc, cont = _make("mjdrive/Track-v1"), _make()
    disc.reset(seed=0)
    cont.reset(seed=0)
    for a in seq:  # every action once or more; no wall is reached
        o1, r1, term1, _, info1 = disc.step(a)
        o2, r2, term2, _, info2 = cont.step(DISCRETE_AS_CONTINUOUS[a].astype(np.float32))
        assert np.array_equal(o1, o2) and r1 == r2 and not (term1 or term2)
    assert info1["distance"] == info2["distance"] > 2.0


def test_steer_turns_the_nose_left_at_a_standstill():
    env = _make()
    _, info = env.reset(seed=0)
    yaw0 = info["yaw"]
    for _ in range(5):
        _, _, _, _, info = env.step(np.array([0.0, 1.0], np.float32))
    assert info["yaw"] - yaw0 > 0.3  # about 1.5 rad/s asked for 0.5 s
    x0, y0, _ = env.unwrapped.track.start_pose(0.0)
    assert np.hypot(info["x"] - x0, info["y"] - y0) < 0.5  # on the spot


BAD = [
    (np.array([np.nan, 0.0]), ValueError, "finite"),
    ([0.0, np.inf], ValueError, "finite"),
    (np.array([-np.inf, 0.0], np.float32), ValueError, "finite"),
    ([1.0001, 0.0], ValueError, "ClipAction"),
    (np.array([0.0, -1.5], np.float32), ValueError, r"\[-1, 1\]\^2"),
    (3, ValueError, r"shape \(2,\).*Track-v1"),
    ([0.1, 0.2, 0.3], ValueError, r"got shape \(3,\)"),
    (np.zeros((1, 2)), ValueError, r"got shape \(1, 2\)"),
    ("ab", TypeError, "real numbers"),
    (None, TypeError, "real numbers"),
    ([True, False], TypeError, "real numbers"),
    ([1j, 0], TypeError, "real numbers"),
    ({"speed": 1}, TypeError, "real numbers"),
]


@pytest.mark.parametrize("action, error, match", BAD, ids=[repr(b[0]) for b in BAD])
def test_bad_actions_raise_and_leave_the_episode_as_it_was(action, error, match):
    env, ref = _make(), _make()
    env.reset(seed=0)
    ref.reset(seed=0)
    good = np.array([0.5, 0.2], np.float32)
    env.step(good)
    ref.step(good)
    with pytest.raises(error, match=match):
        env.step(action)
    assert np.array_equal(env.step(good)[0], ref.step(good)[0])


def test_validate_accepts_the_edges_and_ints_and_batches_only_when_asked():
    assert np.array_equal(validate_continuous_action([1, -1]), [1.0, -1.0])
    assert validate_continuous_action(np.float32([1.0, -1.0])).dtype == np.float64
    assert validate_continuous_action(np.zeros((4, 2)), batched=True).shape == (4, 2)
    with pytest.raises(ValueError, match="shape"):
        validate_continuous_action(np.zeros((4, 2)))


def test_same_seed_same_trajectory():
    def rollout():
        env = _make(task="dynamic_start")
        obs, _ = env.reset(seed=7)
        env.action_space.seed(7)
        rows = [obs]
        for _ in range(60):
            obs, r, term, trunc, info = env.step(env.action_space.sample())
            rows.append(np.r_[obs, r, info["x"], info["y"]])
            if term or trunc:
                obs, _ = env.reset()
                rows.append(obs)
        return rows

    a, b = rollout(), rollout()
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def test_continuous_vector_env_is_bit_identical_to_single_envs_with_autoresets():
    """N continuous cars in the threaded vector env step exactly as N single continuous envs
    (200 steps of random boxes on the oval, short episodes so autoresets happen)."""
    from gymnasium.vector import AutoresetMode, SyncVectorEnv

    from mjdrive.gym_env import TrackEnv
    from mjdrive.vector import TrackVectorEnv

    kw = {"time_limit": 8.0, "stall_time": 2.0}
    n = 3
    ref = SyncVectorEnv(
        [lambda: TrackEnv("dynamic_start", "oval", task_kwargs=dict(kw), continuous=True)] * n,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    vec = gymnasium.make_vec(
        "mjdrive/TrackContinuousDynamicStart-v1", num_envs=n, num_threads=2, track="oval",
        task_kwargs=dict(kw),
    )  # fmt: skip
    assert isinstance(vec, TrackVectorEnv) and vec.action_space.shape == (n, 2)
    rng = np.random.default_rng(0)
    ends = 0
    try:
        o_ref, _ = ref.reset(seed=5)
        o_vec, _ = vec.reset(seed=5)
        assert np.array_equal(o_ref, o_vec)
        for _ in range(200):
            actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
            actions[:, 0] = np.abs(actions[:, 0])  # mostly forward, so checkpoints are met
            expected, actual = ref.step(actions), vec.step(actions)
            for x, y in zip(expected[:4], actual[:4], strict=True):
                assert np.array_equal(x, y)
            for key in ("distance", "r_cp", "collision", "stalled", "x", "y", "yaw"):
                assert np.array_equal(expected[4][key], actual[4][key]), key
            ends += int(expected[2].sum() + expected[3].sum())
        assert ends >= 3, "no autoreset happened: the comparison would mean little"
        with pytest.raises(ValueError, match="shape"):
            vec.step(np.zeros((n, 3), np.float32))
        with pytest.raises(ValueError, match="finite"):
            vec.step(np.full((n, 2), np.nan, np.float32))
    finally:
        ref.close()
        vec.close()
