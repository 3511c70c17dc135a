"""n-step returns and reward scaling: hand-computed transitions, and the trainer wiring."""

import numpy as np
import pytest
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.agent.n_step import NStepAccumulator
from mjdrive.train.config import TrainConfig

G = 0.9


def _obs(k):
    return np.full(2, k, dtype=np.float32)


def test_n_step_returns_and_terminal_flush():
    acc = NStepAccumulator(1, 3, G)
    out = []
    for k, r in enumerate([1.0, 2.0, 3.0, 4.0]):
        out += acc.push(0, _obs(k), k, r, _obs(k + 1), False, False)
    # two complete 3-step transitions so far: from steps 0 and 1
    assert [t[1] for t in out] == [0, 1]
    assert out[0][2] == pytest.approx(1 + G * 2 + G**2 * 3)
    assert out[1][2] == pytest.approx(2 + G * 3 + G**2 * 4)
    assert np.array_equal(out[0][3], _obs(3)) and not out[0][4]
    # termination flushes the queue: 3-, 2- and 1-step returns, all done
    end = acc.push(0, _obs(4), 4, -10.0, _obs(5), True, False)
    assert [t[1] for t in end] == [2, 3, 4]
    assert [t[2] for t in end] == pytest.approx([3 + G * 4 - G**2 * 10, 4 - G * 10, -10.0])
    assert all(t[4] for t in end) and all(np.array_equal(t[3], _obs(5)) for t in end)
    assert not acc.queues[0]


def test_n_step_truncation_drops_short_tail_and_envs_are_separate():
    acc = NStepAccumulator(2, 2, G)
    assert acc.push(0, _obs(0), 0, 1.0, _obs(1), False, False) == []
    assert acc.push(1, _obs(9), 6, 5.0, _obs(10), False, False) == []  # env 1 untouched
    out = acc.push(0, _obs(1), 1, 1.0, _obs(2), False, True)  # truncated at step 2
    assert len(out) == 1 and out[0][1] == 0 and not out[0][4]  # full 2-step, bootstraps
    assert not acc.queues[0] and len(acc.queues[1]) == 1


def test_one_step_is_identity():
    acc = NStepAccumulator(1, 1, G)
    (t,) = acc.push(0, _obs(0), 3, 2.5, _obs(1), False, False)
    assert t[1:3] == (3, 2.5) and not t[4]


@pytest.mark.slow
def test_trainer_with_n_step_and_reward_scale_reaches_goal(tmp_path):
    cfg = TrainConfig(
        name="ns",
        runs_dir=str(tmp_path),
        track="standin",
        seed=0,
        n_step=3,
        reward_scale=0.1,
        num_envs=4,
        hidden=(64, 64),
        lr=1e-3,
        lr_decay_steps=0,
        loss="huber",
        gamma=0.95,
        buffer_size=50_000,
        learning_starts=500,
        batch_size=64,
        train_freq=2,
        target_update_interval=250,
        exploration_episodes=20,
        eps_k_max=200,
        eps_min=0.02,
        max_episodes=0,
        max_env_steps=12_000,
        eval_every=20,
        checkpoint_every=100,
        progress=False,
        tensorboard=False,
    )
    result = dqn.train(cfg, env_fn=make_standin)
    assert result["best_eval"]["completed"]


@pytest.mark.parametrize(
    "field, value", [("n_step", 0), ("reward_scale", 0.0), ("reward_scale", float("nan"))]
)
def test_bad_values_are_named(field, value):
    with pytest.raises(ValueError, match=field):
        TrainConfig(**{field: value}).validate()
