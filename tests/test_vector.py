"""mjdrive.vector: N cars in one threaded env give exactly what N single envs give."""

from __future__ import annotations

import queue
import threading
import time

import gymnasium
import numpy as np
import pytest
from conftest import require_module
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import mjdrive  # noqa: F401  (registers the ids)
from mjdrive.car import ACTION_TABLE, wheel_targets, wheel_targets_batch
from mjdrive.centerline import load_track
from mjdrive.gym_env import ENV_IDS, TrackEnv
from mjdrive.vector import TrackVectorEnv
from mjdrive.vector.pool import StepPool

#: Short episodes on the short track, so 500 steps see every kind of episode end.
TASK_KWARGS = {"time_limit": 12.0, "stall_time": 3.0}


def _policy(obs: np.ndarray, t: int, rng: np.random.Generator) -> np.ndarray:
    """Cars 0, 4 .. steer toward the next checkpoint (goals, crashes at speed); 1, 5 .. do
    so slowly (time limits); 2, 6 .. act at random (reversing, re-crossing); 3, 7 .. turn on
    the spot (stalls)."""
    err = obs[:, 9]
    steer = np.where(err > 0.15, 3, np.where(err < -0.15, 2, 0))
    a = steer.copy()
    a[1::4] = steer[1::4] if t % 2 == 0 else 1
    a[2::4] = rng.integers(0, 7, len(a[2::4]))
    a[3::4] = 4 if t % 3 == 0 else 1
    return a


def _assert_same(a, b, where: str) -> None:
    """Equal values, dtypes and keys, NaN == NaN; recursing into info dicts."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{where}: keys {set(a) ^ set(b)}"
        for key in a:
            _assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert b.dtype == object and a.shape == b.shape, where
        for x, y in zip(a, b, strict=True):
            assert (x is None) == (y is None), where
            if x is not None:
                _assert_same(x, y, where)
    else:
        a, b = np.asarray(a), np.asarray(b)
        assert a.dtype == b.dtype, f"{where}: dtype {a.dtype} != {b.dtype}"
        assert np.array_equal(a, b, equal_nan=True), f"{where}: {a} != {b}"


def _run_pair(task, task_kwargs, n=4, steps=500, seed=3, num_threads=2):
    """Steps a SyncVectorEnv of n single TrackEnvs and a TrackVectorEnv side by side."""
    ref = SyncVectorEnv(
        [lambda: TrackEnv(task, "oval", task_kwargs=dict(task_kwargs))] * n,
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    vec = TrackVectorEnv(n, task, "oval", task_kwargs=dict(task_kwargs), num_threads=num_threads)
    ends = {"terminated": 0, "truncated": 0, "goal": 0, "collision": 0, "stalled": 0,
            "diverged": 0}  # fmt: skip
    try:
        obs, info = ref.reset(seed=seed)
        _assert_same(obs, (got := vec.reset(seed=seed))[0], "reset obs")
        _assert_same(info, got[1], "reset info")
        rng = np.random.default_rng(seed)
        for t in range(steps):
            actions = _policy(obs, t, rng)
            expected, actual = ref.step(actions), vec.step(actions)
            for name, x, y in zip(("obs", "reward", "terminated", "truncated", "info"),
                                  expected, actual, strict=True):  # fmt: skip
                _assert_same(x, y, f"step {t} {name}")
            obs, info = expected[0], expected[4]
            ends["terminated"] += int(expected[2].sum())
            ends["truncated"] += int(expected[3].sum())
            if "final_info" in info:
                for key in ("goal", "collision", "stalled", "diverged"):
                    ends[key] += int(info["final_info"][key][info["_final_info"]].sum())
    finally:
        ref.close()
        vec.close()
    return ends


@pytest.mark.parametrize(
    "task, extra",
    [
        ("dynamic_start", {}),
        ("fixed_start", {"lateral_jitter": 0.4, "yaw_jitter": 0.2}),
        # Domain randomisation (per-car models), range noise, held starts, fixed-start mixing.
        (
            "dynamic_start",
            {
                "range_noise": 0.05,
                "friction_range": (0.6, 1.4),
                "motor_gain_range": (0.7, 1.2),
                "start_period": 2,
                "fixed_start_fraction": 0.5,
            },
        ),
    ],
    ids=["dynamic", "fixed-jitter", "randomised"],
)
def test_vector_env_is_bit_identical_to_single_envs_over_500_steps_with_autoresets(task, extra):
    ends = _run_pair(task, {**TASK_KWARGS, **extra})
    # The comparison only means something if the autoresets really happened.
    assert ends["terminated"] >= 5 and ends["collision"] >= 1 and ends["stalled"] >= 1, ends
    assert ends["truncated"] + ends["goal"] >= 1, ends


@pytest.mark.parametrize("how", ["nan_qpos", "mujoco_warning"])
def test_diverged_physics_ends_the_episode_exactly_as_in_the_single_env(how, monkeypatch):
    """Each episode's physics goes bad 0.5 s in (a NaN position, or a MuJoCo warning such as
    an unstable acceleration): both envs must end and report it identically."""
    import mujoco

    step1 = mujoco.mj_step1
    badqacc = int(mujoco.mjtWarning.mjWARN_BADQACC)

    def bad_step1(m, d):
        step1(m, d)
        if 0.49 < d.time < 0.51:
            if how == "nan_qpos":
                d.qpos[0] = np.nan
            else:
                d.warning.number[badqacc] += 1

    monkeypatch.setattr(mujoco, "mj_step1", bad_step1)
    ends = _run_pair("dynamic_start", TASK_KWARGS, n=3, steps=40)
    assert ends["diverged"] >= 6 and ends["terminated"] >= ends["diverged"], ends


def test_one_two_and_three_threads_give_identical_results():
    runs = []
    for threads in (1, 2, 3):
        env = TrackVectorEnv(5, "dynamic_start", "oval", task_kwargs=TASK_KWARGS,
                             num_threads=threads)  # fmt: skip
        assert env.num_threads == threads
        obs, _ = env.reset(seed=11)
        rng = np.random.default_rng(0)
        trace = [obs]
        for t in range(200):
            obs, reward, terminated, truncated, info = env.step(_policy(obs, t, rng))
            trace += [obs, reward, terminated, truncated, info["x"], info["distance"]]
        env.close()
        runs.append(trace)
    for other in runs[1:]:
        for a, b in zip(runs[0], other, strict=True):
            assert np.array_equal(a, b)


def test_a_paused_car_stands_still_and_the_others_step_as_without_it():
    """pause(): the paused car's physics does not advance until reset() resets it; the other
    cars give bit for bit what they give without the pause (on 1 and 2 threads)."""
    for threads in (1, 2):
        runs = []
        for paused in (False, True):
            env = TrackVectorEnv(3, "dynamic_start", "oval", task_kwargs=TASK_KWARGS,
                                 num_threads=threads)  # fmt: skip
            obs, _ = env.reset(seed=3)
            rng = np.random.default_rng(0)
            trace = []
            for t in range(60):
                if paused and t == 10:
                    env.pause(np.array([False, True, False]))
                    held = (env.physics.qpos[1].copy(), float(env.physics.time[1]))
                obs, reward, *_, info = env.step(_policy(obs, t, rng))
                trace += [obs[[0, 2]], reward[[0, 2]], info["x"][[0, 2]]]
            if paused:
                assert np.array_equal(env.physics.qpos[1], held[0])
                assert env.physics.time[1] == held[1]
                env.reset(seed=3)  # a reset ends the pause
                t0 = float(env.physics.time[1])
                env.step(np.zeros(3, dtype=int))
                assert env.physics.time[1] > t0
            env.close()
            runs.append(trace)
        for a, b in zip(*runs, strict=True):
            assert np.array_equal(a, b)


def test_pause_refuses_a_mask_that_is_not_one_bool_per_car():
    env = TrackVectorEnv(2, "dynamic_start", "oval", num_threads=1)
    try:
        env.reset(seed=0)
        for bad in ([True, False, True], np.array([1, 0]), "x"):
            with pytest.raises(ValueError, match=r"pause\(\) takes a bool array of shape \(2,\)"):
                env.pause(bad)
    finally:
        env.close()


def test_batched_projection_and_drive_controller_match_the_scalar_ones():
    rng = np.random.default_rng(0)
    track = load_track("paper")
    s = rng.uniform(0, track.length, 2000)
    p = track.point_at(s) + rng.normal(0, 1.5, (2000, 2))
    hint = np.mod(s + rng.normal(0, 3, 2000), track.length)
    got_s, got_lat = track.project_batch(p[:, 0], p[:, 1], hint)
    want = np.array([track.project(x, y, s_hint=h) for (x, y), h in zip(p, hint, strict=True)])
    assert np.array_equal(got_s, want[:, 0]) and np.array_equal(got_lat, want[:, 1])

    commands = np.vstack([ACTION_TABLE, rng.uniform(-20, 20, (500, 3)), [[5.0, 0.0, -0.0]]])
    v = rng.uniform(-5, 21, len(commands))
    got = wheel_targets_batch(commands, v, 0.1, 0.5, 0.2, 100.0)
    want = np.array(
        [wheel_targets(c, x, 0.1, 0.5, 0.2, 100.0) for c, x in zip(commands, v, strict=True)]
    )
    assert np.array_equal(got, want)


def test_spaces_metadata_and_info_layout():
    env = TrackVectorEnv(3, track="oval", num_threads=1)
    try:
        assert env.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
        assert env.single_action_space == gymnasium.spaces.Discrete(7)
        assert env.action_space == gymnasium.spaces.MultiDiscrete([7, 7, 7])
        assert env.observation_space.shape == (3, 10)
        obs, info = env.reset(seed=0)
        assert obs.dtype == np.float32 and env.observation_space.contains(obs)
        single = TrackEnv("fixed_start", "oval")
        _, single_info = single.reset(seed=0)
        assert {k for k in info if not k.startswith("_")} == set(single_info)
        assert all(info["_" + k].all() for k in single_info)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward.shape == (3,) and terminated.dtype == bool and truncated.dtype == bool
    finally:
        env.close()


def test_reset_takes_seed_lists_and_a_reset_mask():
    env = TrackVectorEnv(3, "dynamic_start", "oval", num_threads=2)
    try:
        obs, info = env.reset(seed=[7, None, 9])
        single = TrackEnv("dynamic_start", "oval")
        assert np.array_equal(obs[2], single.reset(seed=9)[0])
        before, _ = env.step(np.zeros(3, dtype=int))[:2]
        obs, info = env.reset(
            seed=[None, None, 9], options={"reset_mask": np.array([0, 0, 1], bool)}
        )
        assert np.array_equal(obs[:2], before[:2]) and np.array_equal(
            obs[2], single.reset(seed=9)[0]
        )
        assert info["_x"].tolist() == [False, False, True]
        with pytest.raises(ValueError, match="reset_mask"):
            env.reset(options={"reset_mask": np.zeros(3, bool)})
        with pytest.raises(ValueError, match="one per car"):
            env.reset(seed=[1, 2])
    finally:
        env.close()
    # task_kwargs["random"] seeds car i with random + i, as TrackEnv's "random" seeds one.
    env = TrackVectorEnv(2, "dynamic_start", "oval", task_kwargs={"random": 5}, num_threads=1)
    obs, _ = env.reset()
    env.close()
    for i in range(2):
        single = TrackEnv("dynamic_start", "oval", task_kwargs={"random": 5 + i})
        assert np.array_equal(obs[i], single.reset()[0])


def test_an_env_dropped_without_close_stops_its_threads():
    before = set(threading.enumerate())
    env = TrackVectorEnv(3, track="oval", num_threads=3)
    env.reset(seed=0)
    workers = [t for t in threading.enumerate() if t not in before]
    assert len(workers) == 2  # the caller is the third thread
    del env
    for t in workers:
        t.join(timeout=5.0)
        assert not t.is_alive()


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_make_vec_returns_the_vector_env_for_every_id(env_id):
    env = gymnasium.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point",
                             num_threads=2, track="oval")  # fmt: skip
    try:
        assert isinstance(env, TrackVectorEnv) and env.num_envs == 2 and env.num_threads == 2
        assert env.task.dynamic_start == (ENV_IDS[env_id] == "dynamic_start")
        obs, _ = env.reset(seed=0)
        obs, *_ = env.step(np.array([0, 6]))
        assert obs.shape == (2, 10)
    finally:
        env.close()


@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"num_envs": 0}, ValueError, "num_envs must be >= 1"),
        ({"num_envs": -1}, ValueError, "num_envs must be >= 1"),
        ({"num_envs": "x"}, TypeError, "num_envs must be an int"),
        ({"num_envs": 2, "num_threads": 0}, ValueError, "num_threads must be >= 1"),
        ({"num_envs": 2, "num_threads": "x"}, TypeError, "num_threads must be an int"),
    ],
)
def test_bad_num_envs_and_num_threads_are_clear_errors(kwargs, error, match):
    with pytest.raises(error, match=match):
        gymnasium.make_vec("mjdrive/Track-v1", vectorization_mode="vector_entry_point",
                           track="oval", **kwargs)  # fmt: skip
    with pytest.raises(error, match=match):
        TrackVectorEnv(track="oval", **kwargs)


def test_bad_actions_name_the_problem():
    env = TrackVectorEnv(2, track="oval", num_threads=1)
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r"shape \(2,\)"):
            env.step(np.zeros(3, dtype=int))
        with pytest.raises(ValueError, match="action 7 of car 1 is out of range"):
            env.step(np.array([0, 7]))
        with pytest.raises(ValueError, match="integers"):
            env.step(np.array([0.0, 1.5]))
        env.step(np.array([0.0, 1.0]))  # integral floats are fine, as in the single env
        with pytest.raises(ValueError, match="random"):
            TrackVectorEnv(2, track="oval", task_kwargs={"random": np.random.RandomState(0)})
    finally:
        env.close()


def test_step_before_reset_and_after_close_raise():
    env = TrackVectorEnv(2, track="oval", num_threads=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2, dtype=int))
    env.reset(seed=0)
    workers = [t for t in threading.enumerate() if t.name.startswith("mjdrive-vector")]
    assert workers
    env.close()
    assert not any(t.is_alive() for t in workers)
    with pytest.raises(RuntimeError, match="closed"):
        env.step(np.zeros(2, dtype=int))


def test_an_error_in_a_worker_reaches_the_caller_and_the_pool_keeps_working():
    done = []

    def fn(thread, item):
        if item == 5 and not done:
            done.append(item)
            raise KeyError("boom")

    pool = StepPool(fn, 3)
    with pytest.raises(KeyError, match="boom"):
        pool.run(20)
    pool.run(20)  # no hang, no stale state
    pool.close()


def test_every_item_runs_once_per_run_and_never_after_it():
    current, seen = [0], []
    lock = threading.Lock()

    def fn(thread, item):
        if item % 3 == 0:
            time.sleep(1e-5)
        with lock:
            seen.append((current[0], item))

    pool = StepPool(fn, 4)
    try:
        for run in range(200):
            current[0] = run  # what fn reads changes only between runs
            pool.run(run % 7)
        want = sorted((run, i) for run in range(200) for i in range(run % 7))
        assert sorted(seen) == want
    finally:
        pool.close()


def test_run_never_waits_for_a_worker_that_has_not_woken():
    # a worker whose core another process holds: the caller steps every item itself
    ran = []
    pool = StepPool(lambda thread, item: ran.append((thread, item)), 2)
    try:
        asleep = queue.SimpleQueue()
        pool._go[0], awake = asleep, pool._go[0]  # the worker never gets this run's wake-up
        done = threading.Event()
        t = threading.Thread(target=lambda: (pool.run(8), done.set()), daemon=True)
        t.start()
        assert done.wait(10), "run() waited for a worker that never woke"
        assert sorted(ran) == [(0, i) for i in range(8)]
        pool._go[0] = awake
        awake.put(True)  # a late wake-up between two runs takes no item
        ran.clear()
        pool.run(8)
        assert sorted(item for _, item in ran) == list(range(8))
    finally:
        pool._go[0] = awake
        pool.close()


@pytest.mark.gl  # skips without a usable backend, fails under CI=true
def test_render_shows_the_chosen_car():
    env = TrackVectorEnv(2, "dynamic_start", "oval", render_mode="rgb_array", width=64,
                         height=48, camera="chase", num_threads=1)  # fmt: skip
    try:
        env.reset(seed=0)
        frame0 = env.render()
        env.render_env_index = 1
        frame1 = env.render()
        assert frame0.shape == frame1.shape == (48, 64, 3) and frame0.dtype == np.uint8
        assert not np.array_equal(frame0, frame1)  # two cars at two different starts
        env.render_env_index = 2
        with pytest.raises(ValueError, match="render_env_index"):
            env.render()
    finally:
        env.close()


def test_sb3_adapter_steps_continuous_actions():
    """A Box action reaches each car whole, (n, 2), not flattened to (n,): every car drives
    as a single env given its own action does."""
    require_module("stable_baselines3", "bench")
    from mjdrive.train.actor_learner.sb3_vec_env import SB3VecEnv

    actions = np.array([[1.0, 0.0], [0.5, 1.0], [-1.0, -1.0]], dtype=np.float32)
    venv = SB3VecEnv(TrackVectorEnv(3, "dynamic_start", "oval", continuous=True, num_threads=1))
    singles = [TrackEnv("dynamic_start", "oval", continuous=True) for _ in range(3)]
    try:
        assert venv.action_space.shape == (2,)
        venv.seed(0)
        venv.reset()
        for i, env in enumerate(singles):
            env.reset(seed=i)
        for _ in range(5):
            obs, rewards, dones, infos = venv.step(actions)
            expected = [env.step(a)[0] for env, a in zip(singles, actions, strict=True)]
            np.testing.assert_array_equal(obs, np.stack(expected))
        assert not np.array_equal(obs[0], obs[1])  # the cars took different actions
    finally:
        venv.close()
        for env in singles:
            env.close()


@pytest.mark.slow  # imports torch and SB3 and trains: ~10 s
def test_sb3_trains_on_the_adapter():
    require_module("stable_baselines3", "bench")
    from mjdrive.train.actor_learner.sb3_vec_env import SB3VecEnv
    from stable_baselines3 import DQN
    from stable_baselines3.common.vec_env import VecMonitor

    venv = SB3VecEnv(TrackVectorEnv(4, "dynamic_start", "oval", task_kwargs=TASK_KWARGS,
                                    num_threads=2))  # fmt: skip
    env = VecMonitor(venv)
    model = DQN("MlpPolicy", env, learning_starts=64, buffer_size=2000, batch_size=32,
                train_freq=4, seed=0, device="cpu")  # fmt: skip
    model.learn(400)
    assert model.num_timesteps >= 400
    obs = env.reset()
    assert obs.shape == (4, 10)
    obs, rewards, dones, infos = env.step(np.zeros(4, dtype=int))
    assert rewards.dtype == np.float32 and len(infos) == 4 and "distance" in infos[0]
    env.close()
    with pytest.raises(ValueError, match="SAME_STEP"):
        SB3VecEnv(SyncVectorEnv([lambda: TrackEnv(track="oval")]))
