"""Gymnasium ids: check_env, spaces, terminated/truncated, vector envs, fps."""

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import mjdrive
from mjdrive.gym_env import ENV_IDS


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_check_env(env_id):
    env = gymnasium.make(env_id, track="oval")
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space == gymnasium.spaces.Box(
        env.observation_space.low, env.observation_space.high, (10,), np.float32
    )
    assert env.action_space == gymnasium.spaces.Discrete(7)
    assert env.metadata["render_fps"] == 10


def test_task_kwarg_and_info_diagnostics():
    env = gymnasium.make("mjdrive/Track-v1", task="dynamic_start", track="oval")
    obs, info = env.reset(seed=5)
    for key in (
        "arc_length",
        "start_arc_length",
        "distance",
        "checkpoint",
        "collision",
        "goal",
        "sim_time",
        "r_goal",
        "r_col",
        "r_cp",
        "r_rev",
        "r_time",
    ):
        assert key in info
    obs2, info2 = env.reset(seed=5)
    assert info2["start_arc_length"] == info["start_arc_length"]
    assert np.array_equal(obs, obs2)


def test_collision_and_stall_are_terminated():
    env = gymnasium.make("mjdrive/TrackFixedStart-v1", track="oval")
    env.reset(seed=0)
    terminated = truncated = False
    for _ in range(300):
        _, _, terminated, truncated, info = env.step(0)
        if terminated or truncated:
            break
    assert terminated and not truncated and info["collision"]
    env = gymnasium.make(
        "mjdrive/TrackFixedStart-v1", track="oval", task_kwargs={"stall_time": 3.0}
    )
    env.reset(seed=0)
    for _ in range(100):
        _, reward, terminated, truncated, info = env.step(1)  # brake: never moves
        if terminated or truncated:
            break
    assert terminated and not truncated and info["stalled"] and not info["collision"]
    assert info["r_col"] == env.unwrapped.dm_env.task.rewards["stall_penalty"] == -100.0


def test_time_limit_truncates():
    env = gymnasium.make("mjdrive/Track-v1", track="oval", task_kwargs={"time_limit": 2.0})
    env.reset(seed=0)
    steps = 0
    for _ in range(100):
        _, _, terminated, truncated, info = env.step(1)
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and steps == 20


def test_vector_env():
    envs = gymnasium.vector.SyncVectorEnv(
        [lambda: gymnasium.make("mjdrive/TrackDynamicStart-v1", track="oval")] * 2
    )
    obs, _ = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 10)
    for _ in range(30):
        obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert obs.shape == (2, 10) and rew.shape == (2,)
    envs.close()


def test_register_is_idempotent():
    mjdrive.register_envs()
    assert set(ENV_IDS) <= set(gymnasium.registry)


def test_render_rgb_array():
    env = gymnasium.make(
        "mjdrive/Track-v1", track="oval", render_mode="rgb_array", camera="top", width=96, height=72
    )
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (72, 96, 3) and frame.dtype == np.uint8
    assert frame.std() > 1.0  # not a blank image
    env.close()
    plain = gymnasium.make("mjdrive/Track-v1", track="oval")
    plain.reset(seed=0)
    with pytest.raises(RuntimeError, match="render_mode='rgb_array'"):
        plain.unwrapped.render()


@pytest.mark.parametrize("old", ["mjdrive/Track-v0", "mjdrive/TrackDynamicStart-v0"])
def test_v0_ids_are_gone_and_name_v1(old):
    """-v0 changed dynamics twice under one id; asking for it names the comparable -v1 id."""
    with pytest.raises(gymnasium.error.DeprecatedEnv, match=old.replace("-v0", "-v1")):
        gymnasium.make(old)


def test_fixed_start_fraction_mixes_fixed_starts_into_the_dynamic_start():
    """1: every draw is the fixed start (jittered); 0.5: some are, some are not; out of
    [0, 1]: a clear error."""

    def starts(fraction, n=12):
        env = gymnasium.make(
            "mjdrive/TrackDynamicStart-v1",
            track="oval",
            task_kwargs={"fixed_start_fraction": fraction, "random": 3},
        )
        out = [env.reset()[1]["start_arc_length"] for _ in range(n)]
        env.close()
        return np.array(out)

    assert (starts(1.0) == 0.0).all()
    half = starts(0.5)
    assert 0 < (half == 0.0).sum() < len(half)
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="fixed_start_fraction"):
            starts(bad, n=1)


def test_a_step_after_the_episode_ended_asks_for_a_reset():
    env = gymnasium.make(
        "mjdrive/TrackFixedStart-v1", track="oval", task_kwargs={"time_limit": 0.3}
    )
    env.reset(seed=0)
    truncated = False
    for _ in range(10):
        *_, terminated, truncated, _ = env.step(0)
        if terminated or truncated:
            break
    assert truncated
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)
    env.reset(seed=1)
    env.step(0)  # a reset lets it go on
