"""Resume, for real: a resumed run on the real env continues as the run that never stopped.

The promise (``--mode sync``, the mjdrive env, issue #32): a run stopped at a checkpoint and
resumed from it has, from the checkpoint on, the same future as a run that was never stopped,
but for the episodes that were in progress in the envs at the checkpoint, which a resume
abandons (docs/TRAINING.md, "What resume guarantees"): the same ``metrics.csv`` and
``eval.csv`` rows after the checkpoint (all columns but ``wall_time``; so the same episode
returns and the same env start draws, ``start_arc_length``), and the same final checkpoint
(Q-networks, optimiser, counters, replay, and every random state: python, numpy, torch, the
exploration and replay-sampling generators, each car's start sequence), bit for bit.

Since the episodes in progress are abandoned, the run that never stopped is compared with
the process that never stopped and abandons them at the same point: at the checkpoint it
drops what a stop drops (the episodes that ended in the same vector step after the
checkpoint's one), and its actor starts over as ``build_run`` builds it (new episodes in
every env, empty n-step queues; with ``--no-save-buffer`` an empty replay). Its random
states are never saved or restored, so a state a resume fails to restore shows up as a
different future. That is the point of these tests: resuming one checkpoint twice is
deterministic whether or not anything is restored, and the stand-in env of
``tests/test_train_resume.py`` has no start draws to lose. ``scripts/check_resume_mutations.py``
deletes each restore in ``train/runs/build.py`` in turn and checks that a test here fails.

The second half checks ``get_rng_state`` / ``set_rng_state`` of the vector env
(``TrackVectorEnv``) and of the single env (``mjdrive.gym_env.TrackEnv``) directly.
"""

from __future__ import annotations

import csv
import random

import gymnasium
import numpy as np
import pytest
import torch
from helpers import TINY_TRAIN, traversed_from_the_start
from mjdrive.train import Actor, dqn
from mjdrive.train.actor_learner import loop_sync
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import load_checkpoint

import mjdrive  # noqa: F401  (registers mjdrive/Track-v1)

#: Interrupted after this many episodes.
K = 12
#: Both runs stop after this many env steps.
STEPS = 1000
#: The real env on the oval, dynamic starts with jitter, 3 s episodes (60 steps): a few
#: seconds per run. (one test runs them with ``train_freq`` 3 and ``start_period`` 2).
BASE = dict(
    TINY_TRAIN,
    num_envs=2,
    track="oval",
    start="dynamic",
    task_kwargs={"time_limit": 3.0, "lateral_jitter": 0.3, "yaw_jitter": 0.1},
    env_threads=1,
    learning_starts=150,
    exploration_episodes=10,
    eval_every=7,
    checkpoint_every=100,
    checkpoint_every_seconds=0.0,
    tensorboard=False,
)


def _rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k != "wall_time"} for r in csv.DictReader(f)]


def _reference(cfg: TrainConfig, k: int, monkeypatch, *, drop_replay: bool, env_fn) -> None:
    """The run that never stopped, abandoning its episodes in progress after episode ``k``.

    ``actor.step`` is wrapped: the step in which episode ``k`` ends returns only the episodes
    up to ``k`` (a stop at ``k`` drops the rest), and before the next step the actor starts
    over as ``build_run`` makes it (``Actor.__init__`` again, on the same envs, Q-network,
    replay and exploration generator) and resets every env, as a resumed run's first
    ``actor.reset`` does.
    """
    build, abandoned = loop_sync.build_run, []

    def build_run(*args, **kwargs):
        run = build(*args, **kwargs)
        actor, counters = run.actor, run.state.counters
        real_step, pending = actor.step, []

        def step():
            if pending:
                pending.clear()
                Actor.__init__(
                    actor,
                    actor.envs,
                    actor.q_net,
                    actor.replay,
                    explore_rng=actor.explore_rng,
                    n_step=cfg.n_step,
                    gamma=cfg.gamma,
                    reward_scale=cfg.reward_scale,
                    device=actor.device,
                    numpy_greedy=actor.numpy_greedy,
                )
                if drop_replay:
                    actor.replay.size = actor.replay.pos = 0
                actor.reset(run.state.eps_now())
            finished = real_step()
            before = counters["episodes"]
            if before < k <= before + len(finished):
                del finished[k - before :]
                pending.append(True)
                abandoned.append(counters["env_steps"])
            return finished

        actor.step = step
        return run

    with monkeypatch.context() as m:
        m.setattr(loop_sync, "build_run", build_run)
        dqn.train(cfg, env_fn=env_fn)
    assert len(abandoned) == 1  # the reference did reach episode k


def _interrupted(cfg: TrainConfig, k: int, env_fn) -> None:
    """The same run stopped after episode ``k`` (its final checkpoint), then resumed."""
    stop = TrainConfig(**{**cfg.to_dict(), "max_episodes": k})
    assert dqn.train(stop, env_fn=env_fn)["episodes"] == k
    assert load_checkpoint(stop.run_dir() + "/checkpoint.pt")["counters"]["episodes"] == k
    dqn.train(cfg, resume=True, env_fn=env_fn)


def _same(a, b, where: str) -> None:
    """``a`` and ``b`` (nested dicts / lists / tensors / arrays) are equal bit for bit."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), f"{where}: keys differ"
        for key in a:
            _same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert isinstance(b, (list, tuple)) and len(a) == len(b), f"{where}: lengths differ"
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _same(x, y, f"{where}[{i}]")
    elif isinstance(a, torch.Tensor):
        assert torch.equal(a, b), f"{where} differs"
    elif isinstance(a, np.ndarray):
        assert np.array_equal(a, b), f"{where} differs"
    else:
        assert a == b or (a != a and b != b), f"{where}: {a!r} != {b!r}"  # NaN: no lap time


def _check_same_future(tmp_path, monkeypatch, env_fn=None, **overrides) -> None:
    kw = dict(BASE, **overrides, runs_dir=str(tmp_path), max_episodes=0, max_env_steps=STEPS)
    ref = TrainConfig(name="ref", **kw)
    res = TrainConfig(name="res", **kw)
    _reference(ref, K, monkeypatch, drop_replay=not res.save_buffer, env_fn=env_fn)
    _interrupted(res, K, env_fn)
    a, b = tmp_path / "ref", tmp_path / "res"
    # the resumed run's future is the reference's: every row after the checkpoint...
    rows_a, rows_b = _rows(a / "metrics.csv"), _rows(b / "metrics.csv")
    assert len(rows_a) > K + 10  # a future long enough to tell
    assert [int(r["episode"]) for r in rows_b] == list(range(1, len(rows_b) + 1))
    for i, (ra, rb) in enumerate(zip(rows_a, rows_b, strict=True)):
        assert ra == rb, f"metrics.csv row {i + 1} differs (checkpoint after episode {K})"
    assert _rows(a / "eval.csv") == _rows(b / "eval.csv")
    # ...and the final checkpoint: networks, optimiser, replay, every random state
    ca, cb = load_checkpoint(a / "checkpoint.pt"), load_checkpoint(b / "checkpoint.pt")
    for c in (ca, cb):
        c["counters"].pop("wall_time")
        c["config"].pop("name")
    _same(ca, cb, "checkpoint")


def test_resumed_run_has_the_uninterrupted_future(tmp_path, monkeypatch):
    """The trainer's own envs (``TrackVectorEnv``), the replay in the checkpoint; 2 envs and
    ``train_freq`` 3, so a training round can fall between two checkpoints' env steps (the
    budget's pending steps are checkpointed), and ``start_period`` 2, so the checkpoint can
    fall inside a start's period (the held start is in the env's RNG state)."""
    kw = {**BASE["task_kwargs"], "start_period": 2}
    _check_same_future(tmp_path, monkeypatch, train_freq=3, task_kwargs=kw)


def test_resumed_run_with_start_priority_has_the_uninterrupted_future(tmp_path, monkeypatch):
    """``--start-priority`` on, past the first traversal from episode 0 (so the checkpoint
    after episode 12 holds the failures of the evaluation after episode 7, which the envs
    start before): the resumed run hands its envs the same failures again, so its starts
    are the uninterrupted run's."""
    traversed_from_the_start(monkeypatch)
    _check_same_future(
        tmp_path,
        monkeypatch,
        start_priority=0.5,
        start_priority_lead=30.0,
        start_priority_spread=20.0,
        start_priority_window=3,
    )


@pytest.mark.slow
def test_a_resumed_procgen_run_has_the_uninterrupted_future(tmp_path, monkeypatch):
    """``--track procgen``: each car's track draws continue (``ProcgenVectorEnv``'s RNG
    state), and the evaluations on training and test tracks are the same."""
    kw = {**BASE["task_kwargs"], "num_tracks": 3, "track_length": 300.0}
    _check_same_future(tmp_path, monkeypatch, track="procgen", task_kwargs=kw, eval_test_tracks=2)


class GlobalNoise(gymnasium.Wrapper):
    """The real single env with observation noise drawn from python's, numpy's and torch's
    global generators (as a user's ``env_fn`` env might draw): mjdrive and the trainer draw
    from none of them during training, so without it their restore could not be seen."""

    def get_rng_state(self):
        return self.env.unwrapped.get_rng_state()

    def set_rng_state(self, state) -> None:
        self.env.unwrapped.set_rng_state(state)

    def _noisy(self, obs):
        noise = random.random() + 2 * np.random.random() + 4 * float(torch.rand(()))
        return (obs + 1e-4 * noise).astype(np.float32)

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        return self._noisy(obs), info

    def step(self, action):
        obs, *rest = self.env.step(action)
        return self._noisy(obs), *rest


def test_resumed_run_has_the_uninterrupted_future_global_rngs(tmp_path, monkeypatch):
    """Single envs (``env_fn``, a ``SyncVectorEnv``) drawing from the global generators, and
    ``--no-save-buffer`` (the replay-sampling generator is restored on its own)."""
    from mjdrive.train.policies.torch_policy import make_env

    def env_fn(start, seed):
        return GlobalNoise(make_env("oval", start, BASE["task_kwargs"], {}, seed))

    _check_same_future(tmp_path, monkeypatch, env_fn, save_buffer=False)


# ---------------------------------------------------------------------- env RNG round trips
START_KW = {"time_limit": 3.0, "lateral_jitter": 0.3, "yaw_jitter": 0.1}


def _vector_env(**task_kwargs):
    return gymnasium.make_vec(
        "mjdrive/Track-v1",
        num_envs=3,
        vectorization_mode="vector_entry_point",
        task="dynamic_start",
        track="oval",
        task_kwargs={**START_KW, "random": 5, **task_kwargs},
        num_threads=1,
    )


def _vector_starts(env, n: int = 3) -> list:
    """``n`` resets' start draws of every car: (start arc length, x, y, yaw) each."""
    out = []
    for _ in range(n):
        _, info = env.reset()
        out.append(np.stack([info[k] for k in ("start_arc_length", "x", "y", "yaw")]))
    return out


def test_vector_env_rng_state_round_trip():
    env = _vector_env()
    try:
        env.reset()
        state = env.get_rng_state()
        first = _vector_starts(env)
        env.set_rng_state(state)
        assert env.get_rng_state()[0]["episodes"] == state[0]["episodes"]
        again = _vector_starts(env)
        for a, b in zip(first, again, strict=True):
            np.testing.assert_array_equal(a, b)
        # a fresh env given the state draws the same starts (what a resume does)
        other = _vector_env(random=99)
        try:
            other.reset()
            different = _vector_starts(other)
            assert not np.array_equal(different[0][0], first[0][0])  # so the test can fail
            other.set_rng_state(state)
            for a, b in zip(first, _vector_starts(other), strict=True):
                np.testing.assert_array_equal(a, b)
        finally:
            other.close()
    finally:
        env.close()


def _single_env(seed: int, **task_kwargs):
    return gymnasium.make(
        "mjdrive/Track-v1",
        task="dynamic_start",
        track="oval",
        task_kwargs={**START_KW, "random": seed, **task_kwargs},
    )


def _single_starts(env, n: int = 3) -> list:
    out = []
    for _ in range(n):
        _, info = env.reset()
        out.append([info[k] for k in ("start_arc_length", "x", "y", "yaw")])
    return out


def test_single_env_rng_state_round_trip():
    env, other = _single_env(5), _single_env(99)
    env.reset()
    other.reset()
    state = env.unwrapped.get_rng_state()
    first = _single_starts(env)
    env.unwrapped.set_rng_state(state)
    assert env.unwrapped.get_rng_state()["episodes"] == state["episodes"]
    assert _single_starts(env) == first
    assert _single_starts(other)[0] != first[0]  # so the test can fail
    other.unwrapped.set_rng_state(state)
    assert other.unwrapped.get_rng_state()["episodes"] == state["episodes"]
    assert _single_starts(other) == first
    env.close()
    other.close()


def test_rng_state_round_trip_mid_start_period():
    env, other = _single_env(5, start_period=2), _single_env(99, start_period=2)
    env.reset()  # episode 1 draws the start of episodes 1 and 2
    other.reset()
    state = env.unwrapped.get_rng_state()
    first = _single_starts(env)
    other.unwrapped.set_rng_state(state)
    assert _single_starts(other) == first
    env.close()
    other.close()


def _vector_bad_states(good: list) -> list:
    return [
        (None, "list of 3 car states"),
        (good[:2], "list of 3 car states, got 2"),
        ({"random": good[0]["random"]}, "list of 3 car states, got dict"),
        ([None] * 3, "car 0's state must be a dict"),
        ([{"episodes": 1}] * 3, "car 0's state must be a dict"),
        ([good[0], good[1], {"random": ("MT19937", [1, 2])}], r"car 2's state\['random'\]"),
        ([good[0], dict(good[1], episodes="x"), good[2]], r"car 1's state\['episodes'\]"),
        ([good[0], dict(good[1], episodes=-1), good[2]], r"car 1's state\['episodes'\]"),
    ]


def test_vector_env_malformed_rng_state_raises_and_restores_nothing():
    env = _vector_env()
    try:
        env.reset()
        good = env.get_rng_state()
        _vector_starts(env, 1)  # moves the state on: a failed restore must not move it back
        now = env.get_rng_state()
        for bad, match in _vector_bad_states(good):
            with pytest.raises(ValueError, match=match):
                env.set_rng_state(bad)
            after = env.get_rng_state()
            for a, b in zip(now, after, strict=True):
                assert a["episodes"] == b["episodes"]
                assert all(
                    np.array_equal(x, y) for x, y in zip(a["random"], b["random"], strict=True)
                )
    finally:
        env.close()


@pytest.mark.parametrize(
    "bad, match",
    [
        (None, "must be a dict"),
        ([{}], "must be a dict"),
        ({"episodes": 1}, "must be a dict"),
        ({"random": "x"}, r"\['random'\] is not a numpy RandomState state"),
        ({"random": ("MT19937", [1, 2])}, r"\['random'\] is not a numpy RandomState state"),
    ],
)
def test_single_env_malformed_rng_state_raises(bad, match):
    env = _single_env(5)
    good = env.unwrapped.get_rng_state()
    with pytest.raises(ValueError, match=match):
        env.unwrapped.set_rng_state(bad)
    with pytest.raises(ValueError, match=r"\['episodes'\] must be an int"):
        env.unwrapped.set_rng_state(dict(good, episodes="x"))
    env.close()
