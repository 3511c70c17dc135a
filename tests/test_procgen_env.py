"""Procedural track envs: the ids, the suite domain, the splits, the cache, bad kwargs.

    python tests/test_procgen_env.py --record   # rewrite tests/golden/procgen_draws.json

Re-recording goes with a version bump of the ``TrackProcgen*`` ids: a changed golden means
the same seed draws other tracks or starts.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import gymnasium
import numpy as np
import pytest

import mjdrive  # noqa: E402, F401  (registers the ids)
from mjdrive import seeds, suite  # noqa: E402
from mjdrive.controllers import drive  # noqa: E402
from mjdrive.gym_env import PROCGEN_CONTINUOUS_ENV_IDS, PROCGEN_ENV_IDS  # noqa: E402
from mjdrive.procedural import generate_track  # noqa: E402
from mjdrive.procedural_set import TrackSet, split_seed  # noqa: E402
from mjdrive.suite.procgen import time_limit  # noqa: E402

DRAWS = Path(__file__).resolve().parent / "golden" / "procgen_draws.json"

#: Short tracks keep every build cheap.
SHORT = {"track_length": 300.0}


def _make(env_id="mjdrive/TrackProcgenDynamicStart-v1", **kw):
    return gymnasium.make(env_id, **{**SHORT, **kw})


def _episode_starts(env, seed, resets, steps=3):
    """``(track index, track seed, first obs, obs after a few steps)`` of each reset."""
    out = []
    obs, info = env.reset(seed=seed)
    for k in range(resets):
        if k:
            obs, info = env.reset()
        first = obs.copy()
        for _ in range(steps):
            obs, *_ = env.step(0)
        out.append((info["track_index"], info["track_seed"], first, obs.copy()))
    return out


def test_the_issue_command_works():
    env = gymnasium.make("mjdrive/TrackProcgen-v1", num_tracks=10)
    obs, info = env.reset(seed=0)
    assert obs.shape == (10,) and 0 <= info["track_index"] < 10
    assert info["track_seed"] == split_seed("train", info["track_index"])
    assert env.unwrapped.track.name == f"procgen-{info['track_seed']}"
    obs, reward, terminated, truncated, info = env.step(0)
    assert "track_index" in info and "r_goal" in info


def test_every_id_is_registered_with_its_task_and_action_space():
    for env_id, task in {**PROCGEN_ENV_IDS, **PROCGEN_CONTINUOUS_ENV_IDS}.items():
        env = _make(env_id, num_tracks=2)
        assert env.unwrapped.task.dynamic_start == (task == "dynamic_start"), env_id
        continuous = env_id in PROCGEN_CONTINUOUS_ENV_IDS
        assert isinstance(env.action_space, gymnasium.spaces.Box) == continuous, env_id
        env.close()


def test_two_resets_can_land_on_different_tracks():
    env = _make(num_tracks=10)
    tracks = [index for index, *_ in _episode_starts(env, seed=1, resets=8, steps=0)]
    assert len(set(tracks)) > 1 and all(0 <= t < 10 for t in tracks)
    # each episode is driven on its track: the env's track is the one info names
    env.reset(seed=2)
    assert env.unwrapped.track.name == f"procgen-{env.unwrapped.track_id()['track_seed']}"


def test_the_test_split_never_yields_a_training_track():
    train = TrackSet("train", 50, length=300.0)
    test = TrackSet("test", 50, length=300.0)
    assert not set(train.seeds()) & set(test.seeds())
    assert min(test.seeds()) == seeds.PROCGEN_TEST > max(train.seeds())
    with pytest.raises(ValueError, match="must be <"):
        split_seed("train", seeds.PROCGEN_SPLIT_SIZE)  # train never reaches test's seeds
    # and the tracks themselves differ, not only their seeds
    train_lines = {train.track(i).centerline.round(3).tobytes() for i in range(10)}
    env = _make(num_tracks=10, split="test")
    for index, track_seed, *_ in _episode_starts(env, seed=0, resets=10, steps=0):
        assert track_seed == seeds.PROCGEN_TEST + index
        assert test.track(index).centerline.round(3).tobytes() not in train_lines


def test_the_same_seed_gives_the_same_tracks_and_starts():
    a = _episode_starts(_make(num_tracks=5), seed=3, resets=4)
    b = _episode_starts(_make(num_tracks=5), seed=3, resets=4)
    c = _episode_starts(_make(num_tracks=5), seed=4, resets=4)
    for (ia, sa, fa, la), (ib, sb, fb, lb) in zip(a, b, strict=True):
        assert (ia, sa) == (ib, sb)
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(la, lb)
    assert [r[0] for r in a] != [r[0] for r in c] or not np.array_equal(a[0][2], c[0][2])


def test_the_cache_never_changes_an_episode():
    small = _make(num_tracks=4, cache_size=1)
    large = _make(num_tracks=4, cache_size=4)
    a = _episode_starts(small, seed=5, resets=6)
    b = _episode_starts(large, seed=5, resets=6)
    for (ia, _, fa, la), (ib, _, fb, lb) in zip(a, b, strict=True):
        assert ia == ib
        np.testing.assert_array_equal(fa, fb)
        np.testing.assert_array_equal(la, lb)
    # the small cache rebuilt tracks it had evicted; the large one built each at most once
    drawn = {index for index, *_ in a} | {0}  # track 0 is built at construction
    assert large.unwrapped.dm_env.builds == len(drawn)
    assert small.unwrapped.dm_env.builds > len(drawn) or len(drawn) == 1
    assert len(small.unwrapped.dm_env._envs) == 1


def test_resume_restores_the_track_draws():
    env = _make(num_tracks=6)
    env.reset(seed=7)
    state = env.unwrapped.get_rng_state()
    ahead = [env.reset()[1]["track_index"] for _ in range(5)]
    env.unwrapped.set_rng_state(state)
    assert [env.reset()[1]["track_index"] for _ in range(5)] == ahead
    with pytest.raises(ValueError, match="get_rng_state"):
        env.unwrapped.set_rng_state({"episodes": 1})


def test_the_suite_domain_draws_a_track_per_episode():
    env = suite.load(
        "procgen", "dynamic_start", task_kwargs={"num_tracks": 3, "random": 0, **SHORT}
    )
    seen = set()
    for _ in range(6):
        ts = env.reset()
        assert ts.observation["state"].shape == (10,)
        assert env.task.track is env.tracks.track(env.track_index)
        assert env.task.dynamic_start
        seen.add(env.track_index)
    assert len(seen) > 1
    # the default time limit allows 2 m/s start to goal; a given one holds on every track
    assert env.task.time_limit == time_limit(env.task.track) == env.task.track.goal_s / 2.0
    fixed = suite.load(
        "procgen", "fixed_start", task_kwargs={"num_tracks": 2, "time_limit": 90.0, **SHORT}
    )
    fixed.reset()
    assert fixed.task.time_limit == 90.0 and not fixed.task.dynamic_start


def test_make_vec_puts_each_car_on_its_own_tracks():
    envs = gymnasium.make_vec(
        "mjdrive/TrackProcgenDynamicStart-v1", num_envs=2, num_tracks=8, **SHORT
    )
    _, info = envs.reset(seed=0)
    assert info["track_index"].shape == (2,)
    seen = {tuple(info["track_index"])}
    for _ in range(3):
        _, info = envs.reset()
        seen.add(tuple(info["track_index"]))
    assert len({i for pair in seen for i in pair}) > 1
    envs.close()


def test_the_episode_after_an_ended_one_steps():
    env = _make(num_tracks=2)
    env.reset(seed=0)
    done = False
    while not done:  # straight ahead, into a wall
        _, _, terminated, truncated, _ = env.step(0)
        done = terminated or truncated
    env.reset()
    env.step(0)  # a new episode: no "step() after the episode ended"


def test_reset_options_choose_the_track_without_changing_the_stream():
    a, b = _make(num_tracks=6), _make(num_tracks=6)
    a.reset(seed=4)
    _, info = b.reset(seed=4, options={"track_index": 5})
    assert (info["track_index"], info["track_seed"]) == (5, split_seed("train", 5))
    assert [a.reset()[1]["track_index"] for _ in range(3)] == [
        b.reset()[1]["track_index"] for _ in range(3)
    ]
    with pytest.raises(ValueError, match="track_index must be a track of the set, 0..5"):
        b.reset(options={"track_index": 6})
    with pytest.raises(ValueError, match="take only 'track_index'"):
        b.reset(options={"track": 1})


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_tracks": 0}, "num_tracks \\(tracks in the set\\) must be an integer >= 1"),
        ({"num_tracks": 2.5}, "num_tracks"),
        ({"split": "validation"}, "split must be one of \\['train', 'test'\\]"),
        ({"difficulty": 3}, "difficulty must be a number in \\[0, 1\\]"),
        ({"difficulty": "insane"}, "difficulty must be"),
        ({"track_length": 10.0}, "track_length must be in \\[300, 20000\\] m"),
        ({"track_length": "long"}, "track_length \\(m\\) must be a positive number"),
        ({"track_width": 30.0}, "track_width must be in \\[3, 12\\] m"),
        ({"cache_size": 0}, "cache_size"),
        ({"task_kwargs": {"track": "oval"}}, "procgen tasks generate their tracks"),
        ({"task_kwargs": {"num_tracks": 3}}, "pass num_tracks to gymnasium.make itself"),
        ({"task_kwargs": {"start_period": 3}}, "start_period=3"),
        ({"task_kwargs": {"goal_reward": "big"}}, "goal_reward"),
    ],
)
def test_bad_kwargs_raise_clear_errors(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _make(**kwargs)


def test_the_scripted_driver_laps_generated_tracks():
    for difficulty in ("easy", "hard"):
        track = generate_track(2, length=400.0, difficulty=difficulty)
        result = drive(track, time_limit=time_limit(track))
        assert result["goal"] and not result["collision"], (difficulty, result)


def test_gymnasium_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    check_env(_make(num_tracks=3).unwrapped, skip_render_check=True)


def test_a_policy_is_evaluated_on_every_track_of_a_set():
    pytest.importorskip("matplotlib")  # mjdrive.analysis needs the train extra
    from mjdrive.analysis.generalization import range_heuristic_policy
    from mjdrive.analysis.track_set_eval import evaluate_track_set, summarize_track_set

    tracks = TrackSet("test", 2, length=300.0, difficulty="easy")
    rows = evaluate_track_set(range_heuristic_policy, tracks, max_episode_seconds=20.0)
    assert [(r["track_index"], r["track_seed"]) for r in rows] == [
        (0, seeds.PROCGEN_TEST),
        (1, seeds.PROCGEN_TEST + 1),
    ]
    assert all(r["cell"] == "procgen_test" and r["episodes"] == 1 for r in rows)
    assert all(0.0 < r["mean_distance"] < tracks.track(i).length for i, r in enumerate(rows))
    summary = summarize_track_set(rows)
    assert summary["tracks"] == 2 and summary["completed"] == 0  # 20 s: too short for a lap
    assert 0.0 < summary["mean_distance_fraction"] < 1.0


def draws() -> list[dict]:
    """The tracks and starts of 6 resets of the dynamic-start id from seed 0."""
    env = _make(num_tracks=10)
    out = []
    for k in range(6):
        _, info = env.reset(seed=0) if k == 0 else env.reset()
        out.append({key: info[key] for key in ("track_index", "track_seed", "start_arc_length")})
    return out


def test_the_draws_of_a_seed_are_the_golden_ones():
    golden = json.loads(DRAWS.read_text(encoding="utf-8"))
    got = draws()
    assert [(d["track_index"], d["track_seed"]) for d in got] == [
        (d["track_index"], d["track_seed"]) for d in golden
    ]
    np.testing.assert_allclose(
        [d["start_arc_length"] for d in got], [d["start_arc_length"] for d in golden], atol=1e-6
    )


if __name__ == "__main__":
    if sys.argv[1:] != ["--record"]:
        sys.exit("usage: python tests/test_procgen_env.py --record")
    DRAWS.write_text(json.dumps(draws(), indent=1) + "\n", encoding="utf-8")
    print(f"wrote {DRAWS}")
