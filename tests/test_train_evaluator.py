"""The Evaluator on its own: greedy drives, --eval-starts, best.pt, background evaluations."""

import math

import numpy as np
import pytest
import torch
from helpers import StandInTrack, make_standin
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.config import TrainConfig
from mjdrive.train.policies.torch_policy import evaluate_policy
from mjdrive.train.policies.training_eval import Evaluator, eval_key
from mjdrive.train.runs.checkpoint import load_checkpoint
from mjdrive.train.runs.logger import RunLogger
from mjdrive.train.runs.session import RunState

from mjdrive import run_folder, seeds


def _cfg(tmp_path, **kw):
    return TrainConfig(
        name="r",
        runs_dir=str(tmp_path),
        hidden=(8,),
        eval_every=1,
        progress=False,
        tensorboard=False,
        seed=2,
        **kw,
    )


def _net(seed):
    torch.manual_seed(seed)
    return QNetwork(10, 7, (8,))


def _parts(tmp_path, **kw):
    cfg = _cfg(tmp_path, **kw)
    run_dir = tmp_path / "r"
    return cfg, Evaluator(cfg, make_standin, run_dir, 10, 7), RunState(cfg), RunLogger(run_dir, cfg)


def test_evaluate_drives_greedily_from_the_fixed_start(tmp_path):
    _, ev, _, log = _parts(tmp_path, eval_episodes=2)
    q = _net(0)
    s, results = ev.evaluate(q)
    want = [  # all drives at once: drive i is a single env seeded FIXED_EVAL + i
        evaluate_policy(
            lambda o: int(q(torch.from_numpy(o[None])).argmax()),
            env=StandInTrack("fixed", 2 + seeds.FIXED_EVAL + i),
        )[0]
        for i in range(2)
    ]
    assert [r["distance"] for r in results] == [r["distance"] for r in want]
    assert s["distance"] == pytest.approx(np.mean([r["distance"] for r in want]))
    assert "starts_distance" not in s and len(results[0]["x"]) == results[0]["steps"] + 1
    log.close()


def test_eval_starts_are_the_same_points_each_evaluation(tmp_path):
    _, ev, _, log = _parts(tmp_path, eval_starts=4)
    starts = []
    reset = ev.starts_envs.reset

    def logged(**kw):
        out = reset(**kw)
        starts.append(list(out[1]["start_arc_length"]))
        return out

    ev.starts_envs.reset = logged
    q = _net(1)
    a, _ = ev.evaluate(q)
    b, _ = ev.evaluate(q)
    assert len(starts) == 2 and starts[0] == starts[1] and len(set(starts[0])) == 4
    assert a["starts_distance"] == b["starts_distance"]
    assert 0 <= a["starts_completed"] <= 4
    log.close()


def _summary(distance, completed=False, minutes=math.nan):
    return {
        "distance": distance,
        "completed": completed,
        "completion_time_min": minutes,
        "return": 0.0,
    }


def _results(distance):
    return [
        {"distance": distance, "x": np.arange(3.0), "y": np.zeros(3), "arc_length": np.arange(3.0)}
    ]


def test_record_keeps_the_best_and_notes_the_first_traversal(tmp_path):
    cfg, ev, state, log = _parts(tmp_path)
    run = tmp_path / "r"
    for ep, (dist, done, minutes) in enumerate(
        [
            (5.0, False, math.nan),
            (3.0, False, math.nan),
            (60.0, True, 2.0),
            (60.0, True, 2.5),
            (60.0, True, 1.5),
        ],
        start=1,
    ):
        state.counters.update(episodes=10 * ep, env_steps=100 * ep)
        q = {"w": torch.full((1,), float(ep))}
        ev.record(_summary(dist, done, minutes), _results(dist), state, log, q)
        best = load_checkpoint(run / run_folder.BEST)
        assert best["eval"]["episode"] == {1: 10, 2: 10, 3: 30, 4: 30, 5: 50}[ep]
        assert best["q_net"]["w"].item() == {1: 1, 2: 1, 3: 3, 4: 3, 5: 5}[ep]
    assert state.counters["first_traversal_episode"] == 30
    assert state.counters["fine_tune_from"] == state.sched.fine_tune_from == 31
    log.close()
    rows = run_folder.read_rows(run / run_folder.EVAL)
    assert [int(r["episode"]) for r in rows] == [10, 20, 30, 40, 50]
    assert set(np.load(run / "eval_trajectory_best.npz").files) == {"x", "y", "arc_length"}


def test_best_by_starts_orders_by_completions_then_mean_distance_then_lap(tmp_path):
    cfg = _cfg(tmp_path, eval_starts=3, best_by="starts")
    lo = {**_summary(10.0), "starts_distance": 30.0, "starts_completed": 1}
    hi = {**_summary(2.0), "starts_distance": 20.0, "starts_completed": 2}
    assert eval_key(hi, cfg) > eval_key(lo, cfg)
    assert eval_key(
        {**_summary(60.0, True, 3.0), "starts_distance": 0.0, "starts_completed": 0}, cfg
    ) > eval_key(hi, cfg)
    # every drive completed: the faster lap wins, whatever the cars rolled past their goals
    slow = {**_summary(60.3, True, 18.7), "starts_distance": 40.2, "starts_completed": 3}
    fast = {**_summary(60.1, True, 17.7), "starts_distance": 40.0, "starts_completed": 3}
    assert eval_key(fast, cfg) > eval_key(slow, cfg)
    fixed = _cfg(tmp_path)
    assert eval_key(lo, fixed) > eval_key(hi, fixed)
    assert eval_key(_summary(60.0, True, 2.0), fixed) > eval_key(_summary(60.0, True, 2.5), fixed)


def test_background_evaluation_uses_the_weights_at_submit(tmp_path):
    _, ev, state, log = _parts(tmp_path, eval_starts=2)
    q = _net(3)
    want, _ = ev.evaluate(q)
    state.counters.update(episodes=7, env_steps=70)
    ev.submit(q, dict(state.counters), wall=1.0)
    with torch.no_grad():  # training goes on while it runs
        for p in q.parameters():
            p.add_(torch.randn_like(p))
    state.counters.update(episodes=9, env_steps=90)
    assert ev.poll(state, log, wait=True) == 1 and ev.pending == 0
    ev.close()
    log.close()
    rows = run_folder.read_rows(tmp_path / "r" / run_folder.EVAL)
    assert [(int(r["episode"]), int(r["env_steps"])) for r in rows] == [(7, 70)]
    assert float(rows[0]["distance"]) == pytest.approx(want["distance"], rel=1e-5)
    assert float(rows[0]["starts_distance"]) == pytest.approx(want["starts_distance"], rel=1e-5)
    assert state.best["episode"] == 7


def test_evaluate_batch_drives_each_car_as_a_single_env_would():
    """All drives at once in mjdrive.vector = one single env per drive, seeded seed + i,
    bit for bit, including the cars that end early and are paused."""
    from mjdrive.train.policies.torch_policy import evaluate_batch, load_policy, make_env

    from mjdrive.vector import TrackVectorEnv

    policy = load_policy("pretrained:technical-dynamic")
    kw = {"time_limit": 10.0}
    envs = TrackVectorEnv(
        3, "dynamic_start", "paper", task_kwargs={"random": 7}, environment_kwargs=kw
    )
    batch = evaluate_batch(policy.act_batch, envs, seed=7)
    again = evaluate_batch(policy.act_batch, envs, seed=7)
    envs.close()
    for i, (b, a) in enumerate(zip(batch, again, strict=True)):
        one = evaluate_policy(policy, env=make_env("paper", "dynamic", None, kw, seed=7 + i))[0]
        for key, value in one.items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(b[key], value) and np.array_equal(a[key], value), key
            elif isinstance(value, float) and math.isnan(value):
                assert math.isnan(b[key]) and math.isnan(a[key]), key
            else:
                assert b[key] == value == a[key], key
    assert len({r["start_arc_length"] for r in batch}) == 3
    assert len({r["steps"] for r in batch}) > 1  # some cars ended early and were paused
