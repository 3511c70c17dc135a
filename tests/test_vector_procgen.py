"""The procgen vector env: each car on its own generated tracks, exactly the single env."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest

import mjdrive  # noqa: F401  (registers the ids)
from mjdrive.evaluation import evaluate_batch
from mjdrive.procedural_set import split_seed
from mjdrive.rules import DIAGNOSTICS
from mjdrive.vector import ProcgenVectorEnv

ID = "mjdrive/TrackProcgenDynamicStart-v1"
#: Short tracks and a few of them keep every build cheap.
SET = {"num_tracks": 4, "track_length": 300.0}


def _actions(steps: int, n: int, seed: int = 0) -> np.ndarray:
    """Mostly forward, some turns: episodes that end on walls, so autoreset is exercised."""
    return np.random.default_rng(seed).choice([0, 0, 0, 2, 3], size=(steps, n))


def _single_run(seed: int, actions: np.ndarray) -> list[tuple]:
    """One car's steps in the single env: reset(seed), then reset() after each end."""
    env = gymnasium.make(ID, **SET).unwrapped
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(int(a))
        if terminated or truncated:
            final = (obs, reward, terminated, truncated, info)
            obs, info = env.reset()
            out.append((*final, obs, info))
        else:
            out.append((obs, reward, terminated, truncated, info))
    env.close()
    return out


def _car(info: dict, i: int) -> dict:
    return {k: info[k][i] for k in (*DIAGNOSTICS, "track_index", "track_seed")}


def _assert_same_info(vector_info: dict, single_info: dict) -> None:
    for key, value in vector_info.items():
        assert value == single_info[key], key


def test_each_car_is_the_single_env_with_its_seed():
    n, seed, steps = 3, 11, 160
    actions = _actions(steps, n)
    envs = gymnasium.make_vec(ID, num_envs=n, num_threads=2, **SET)
    assert isinstance(envs, ProcgenVectorEnv)
    obs, info = envs.reset(seed=seed)
    rows = [[(obs[i], 0.0, False, False, _car(info, i))] for i in range(n)]
    ends = 0
    for t in range(steps):
        obs, reward, terminated, truncated, info = envs.step(actions[t])
        for i in range(n):
            if terminated[i] or truncated[i]:
                final = _car(info["final_info"], i)
                step = (info["final_obs"][i], reward[i], terminated[i], truncated[i], final)
                rows[i].append((*step, obs[i], _car(info, i)))
                ends += 1
            else:
                rows[i].append((obs[i], reward[i], False, False, _car(info, i)))
    envs.close()
    assert ends >= n  # every car's episodes ended and restarted on a drawn track
    tracks = set()
    for i in range(n):
        single = _single_run(seed + i, actions[:, i])
        assert len(single) == len(rows[i])
        for got, want in zip(rows[i], single, strict=True):
            np.testing.assert_array_equal(got[0], want[0])
            assert got[1:4] == want[1:4]
            _assert_same_info(got[4], want[4])
            if len(want) == 7:  # the end, then the next episode's first observation
                np.testing.assert_array_equal(got[5], want[5])
                _assert_same_info(got[6], want[6])
                tracks.add(want[6]["track_index"])
    assert len(tracks) > 1


def test_the_threads_do_not_change_the_episodes():
    actions = _actions(60, 2, seed=1)

    def run(threads):
        envs = ProcgenVectorEnv(2, "dynamic_start", num_threads=threads, **SET)
        obs, _ = envs.reset(seed=3)
        seen = [obs]
        for a in actions:
            obs, reward, *_, info = envs.step(a)
            seen += [obs, reward, info["track_index"], info["arc_length"]]
        envs.close()
        return seen

    for a, b in zip(run(1), run(2), strict=True):
        np.testing.assert_array_equal(a, b)


def test_track_indices_pin_each_car_to_its_track():
    envs = ProcgenVectorEnv(3, "fixed_start", track_indices=[2, 0, 2], **SET)
    _, info = envs.reset(seed=0)
    assert list(info["track_index"]) == [2, 0, 2]
    assert list(info["track_seed"]) == [split_seed("train", i) for i in (2, 0, 2)]
    for _ in range(80):  # through autoresets: the same tracks
        _, _, _, _, info = envs.step(np.zeros(3, dtype=int))
        assert list(info["track_index"]) == [2, 0, 2]
    envs.close()


def test_a_greedy_evaluation_drives_every_track_once():
    envs = ProcgenVectorEnv(
        2, "fixed_start", split="test", track_indices=[0, 1], **SET, task_kwargs={"time_limit": 8.0}
    )
    results = evaluate_batch(lambda o: np.zeros(len(o), dtype=int), envs, seed=0)
    assert len(results) == 2 and all(0.0 < r["distance"] < 300.0 for r in results)
    assert all(r["sim_time"] <= 8.0 + 1e-9 for r in results)
    envs.close()


def test_the_random_state_resumes_the_track_sequence():
    envs = ProcgenVectorEnv(2, "dynamic_start", **SET)
    envs.reset(seed=5)
    for a in _actions(40, 2, seed=2):
        envs.step(a)
    state = envs.get_rng_state()
    ahead = [envs.reset()[1]["track_index"].tolist() for _ in range(4)]
    other = ProcgenVectorEnv(2, "dynamic_start", **SET)
    other.reset(seed=99)
    other.set_rng_state(state)
    assert [other.reset()[1]["track_index"].tolist() for _ in range(4)] == ahead
    with pytest.raises(ValueError, match="expected a list of 2 car states"):
        other.set_rng_state(state[:1])
    envs.close()
    other.close()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"track_indices": [0]}, "one track index per car"),
        ({"track_indices": [0, 4]}, "4 is not a track of the set \\(0..3\\)"),
        ({"num_tracks": 0}, "num_tracks"),
        ({"difficulty": "insane"}, "difficulty must be"),
        ({"task_kwargs": {"random": 1.5}}, "task_kwargs\\['random'\\] must be None or an int"),
        ({"num_threads": 0}, "num_threads must be >= 1"),
    ],
)
def test_bad_arguments_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ProcgenVectorEnv(2, "dynamic_start", **{**SET, **kwargs})


def test_bad_actions_raise_clear_errors():
    envs = ProcgenVectorEnv(2, "dynamic_start", **SET)
    envs.reset(seed=0)
    with pytest.raises(ValueError, match="out of range"):
        envs.step(np.array([0, 9]))
    envs.close()
