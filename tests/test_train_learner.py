"""Replay buffer, target sync, the DQN / Double DQN Bellman targets on hand-made numbers, and the
``Learner`` (one gradient step, target period, lr schedule, state) and ``UpdateBudget``."""

import numpy as np
import pytest
import torch
import torch.nn.functional as F
from mjdrive.train.agent.learner import Learner, UpdateBudget, sync_target, td_target
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.agent.replay_buffer import ReplayBuffer
from mjdrive.train.agent.schedules import linear_lr
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import CheckpointError
from torch import nn


def _add(buf, values):
    v = np.asarray(values, dtype=np.float32)
    buf.add(
        np.repeat(v[:, None], buf.obs_dim, 1),
        v.astype(np.uint8),
        v,
        np.repeat(v[:, None] + 0.5, buf.obs_dim, 1),
        v % 2 == 0,
    )


def test_replay_wraparound_keeps_newest():
    buf = ReplayBuffer(5, obs_dim=3, seed=0)
    _add(buf, [0, 1, 2])
    assert len(buf) == 3 and buf.pos == 3
    _add(buf, [3, 4, 5, 6])  # wraps: 5 -> slot 0, 6 -> slot 1
    assert len(buf) == 5 and buf.pos == 2
    assert sorted(buf.rewards.tolist()) == [2, 3, 4, 5, 6]
    assert buf.rewards.tolist() == [5, 6, 2, 3, 4]
    np.testing.assert_array_equal(buf.next_obs[:, 0], buf.rewards + 0.5)
    np.testing.assert_array_equal(buf.dones, buf.rewards % 2 == 0)
    _add(buf, list(range(10, 22)))  # a batch larger than the capacity
    assert sorted(buf.rewards.tolist()) == [17, 18, 19, 20, 21] and len(buf) == 5


def test_replay_sampling_uniform_and_consistent():
    buf = ReplayBuffer(100, obs_dim=2, seed=1)
    _add(buf, list(range(10)))  # only 10 filled: never sample the empty slots
    counts = np.zeros(10)
    for _ in range(2000):
        b = buf.sample(32)
        assert b["obs"].shape == (32, 2) and b["obs"].dtype == np.float32
        assert b["actions"].dtype == np.int64
        np.testing.assert_array_equal(b["obs"][:, 0], b["rewards"])  # rows stay aligned
        np.testing.assert_array_equal(b["next_obs"][:, 0], b["rewards"] + 0.5)
        counts += np.bincount(b["rewards"].astype(int), minlength=10)
    expected = counts.sum() / 10
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert chi2 < 30.0  # 9 dof: p ~ 4e-4 of failing by chance
    assert buf.nbytes == 100 * ReplayBuffer.bytes_per_transition(2)


def test_replay_memory_figure():
    # the figure quoted in docs/TRAINING.md
    assert ReplayBuffer.bytes_per_transition(10) == 86
    assert ReplayBuffer(1000, obs_dim=10).nbytes == 86_000


def test_replay_state_dict_round_trip():
    a = ReplayBuffer(8, obs_dim=2, seed=3)
    _add(a, [1, 2, 3, 4, 5])
    b = ReplayBuffer(8, obs_dim=2, seed=99)
    b.load_state_dict(a.state_dict())
    sa, sb = a.sample(6), b.sample(6)
    for k, v in sa.items():
        np.testing.assert_array_equal(v, sb[k])
    with pytest.raises(ValueError, match="buffer_size"):
        ReplayBuffer(9, obs_dim=2).load_state_dict(a.state_dict())


def test_hard_and_polyak_target_sync():
    torch.manual_seed(0)
    q, qt = QNetwork(4, 3, (8,)), QNetwork(4, 3, (8,))
    before = [p.clone() for p in qt.parameters()]
    sync_target(q, qt, tau=0.25)
    for pt, pb, po in zip(qt.parameters(), before, q.parameters(), strict=True):
        torch.testing.assert_close(pt, 0.25 * po + 0.75 * pb)
    sync_target(q, qt, tau=1.0)
    for pt, po in zip(qt.parameters(), q.parameters(), strict=True):
        assert torch.equal(pt, po)


def _table_net(table):
    """Q(s) = table[s] for one-hot s (a bias-free linear layer)."""
    t = torch.tensor(table, dtype=torch.float32)
    lin = nn.Linear(t.shape[0], t.shape[1], bias=False)
    with torch.no_grad():
        lin.weight.copy_(t.T)
    return lin


def test_double_vs_plain_dqn_target_hand_computed():
    online = _table_net([[1.0, 5.0, 2.0], [0.0, 1.0, 7.0]])
    target = _table_net([[4.0, 0.5, 3.0], [2.0, 6.0, 1.0]])
    next_obs = torch.eye(2)[[0, 1, 0]]
    rewards = torch.tensor([1.0, -1.0, 2.0])
    dones = torch.tensor([0.0, 0.0, 1.0])
    gamma = 0.9
    plain = td_target(online, target, rewards, next_obs, dones, gamma, double=False)
    double = td_target(online, target, rewards, next_obs, dones, gamma, double=True)
    # plain: r + g * max_a Qt(s', a):   1 + .9*4 = 4.6;   -1 + .9*6 = 4.4;   done -> 2
    torch.testing.assert_close(plain, torch.tensor([4.6, 4.4, 2.0]))
    # double: a* = argmax Qonline(s') = [1, 2]; Qt(s', a*) = [0.5, 1.0]
    #   1 + .9*.5 = 1.45;  -1 + .9*1 = -0.1;  done -> 2
    torch.testing.assert_close(double, torch.tensor([1.45, -0.1, 2.0]))


def test_qnetwork_shapes_and_widths():
    q = QNetwork(10, 7, (256, 256))
    assert q(torch.zeros(5, 10)).shape == (5, 7)
    assert [m.out_features for m in q.net if isinstance(m, nn.Linear)] == [256, 256, 7]
    assert q.act(torch.zeros(3, 10)).shape == (3,)


# --- Learner -------------------------------------------------------------------------------
def _cfg(**kw):
    # 1-step targets and a constant rate unless a test asks for more (the trainer's defaults
    # are 3-step with a decay)
    base = dict(
        hidden=(16,),
        batch_size=8,
        buffer_size=100,
        lr=1e-2,
        gamma=0.9,
        target_update_interval=3,
        double_dqn=False,
        n_step=1,
        lr_decay_steps=0,
    )
    return TrainConfig(**{**base, **kw})


def _batch(seed=0, n=8, reward=1.0):
    rng = np.random.default_rng(seed)
    return {
        "obs": rng.random((n, 4), dtype=np.float32),
        "actions": rng.integers(0, 3, n).astype(np.int64),
        "rewards": np.full(n, reward, dtype=np.float32),
        "next_obs": rng.random((n, 4), dtype=np.float32),
        "dones": (rng.random(n) < 0.3).astype(np.float32),
    }


@pytest.mark.parametrize("loss", ["huber", "mse"])
def test_learner_update_returns_the_configured_td_loss(loss):
    torch.manual_seed(0)
    learner = Learner(_cfg(loss=loss), 4, 3)
    b = _batch(reward=30.0)  # TD errors far beyond Huber's delta of 1
    t = {k: torch.from_numpy(v) for k, v in b.items()}
    with torch.no_grad():
        y = td_target(
            learner.q_net, learner.q_net_target, t["rewards"], t["next_obs"], t["dones"], 0.9, False
        )
        q = learner.q_net(t["obs"]).gather(1, t["actions"][:, None]).squeeze(1)
    want = (F.smooth_l1_loss if loss == "huber" else F.mse_loss)(q, y)
    stats = learner.update(b)
    torch.testing.assert_close(stats["loss"], want)
    assert learner.updates == 1


def test_learner_fits_a_fixed_batch():
    torch.manual_seed(0)
    learner = Learner(_cfg(target_update_interval=10**6), 4, 3)
    b = _batch()
    first = learner.update(b)["loss"].item()
    for _ in range(200):
        last = learner.update(b)["loss"].item()
    assert last < 0.1 * first
    stats = learner.take_stats()
    assert stats["n"] == 201 and learner.take_stats() is None


def test_learner_syncs_the_target_every_interval():
    torch.manual_seed(0)
    learner = Learner(_cfg(target_update_interval=3), 4, 3)

    def same():
        return all(
            torch.equal(a, b)
            for a, b in zip(
                learner.q_net.parameters(), learner.q_net_target.parameters(), strict=True
            )
        )

    assert same()
    for k in range(1, 7):
        learner.update(_batch(k))
        assert same() == (k % 3 == 0), k


def test_learner_lr_follows_the_decay_in_env_steps():
    learner = Learner(_cfg(lr=1e-2, lr_final=1e-3, lr_decay_start=100, lr_decay_steps=1000), 4, 3)
    for steps in (0, 100, 600, 1100, 5000):
        learner.update(_batch(), env_steps=steps)
        want = linear_lr(steps, lr=1e-2, lr_final=1e-3, start=100, steps=1000)
        assert learner.lr == pytest.approx(want)
    const = Learner(_cfg(lr=1e-2), 4, 3)
    const.update(_batch(), env_steps=10**6)
    assert const.lr == pytest.approx(1e-2)


def test_learner_state_dict_round_trip_continues_identically():
    torch.manual_seed(0)
    a = Learner(_cfg(), 4, 3)
    for k in range(4):
        a.update(_batch(k))
    torch.manual_seed(1)
    b = Learner(_cfg(), 4, 3)
    b.load_state_dict(a.state_dict())
    assert b.updates == 4
    for k in range(4, 8):
        a.update(_batch(k))
        b.update(_batch(k))
    for pa, pb in zip(a.q_net.parameters(), b.q_net.parameters(), strict=True):
        assert torch.equal(pa, pb)
    wide = Learner(_cfg(hidden=(32,)), 4, 3)
    with pytest.raises(CheckpointError, match="does not fit this run's networks"):
        wide.load_state_dict(a.state_dict())


# --- UpdateBudget --------------------------------------------------------------------------
def test_update_budget_holds_the_ratio_whatever_the_batching():
    cfg = _cfg(learning_starts=17, batch_size=8, train_freq=4, gradient_steps=3, buffer_size=1000)

    def run(n_envs):
        budget, steps, dues = UpdateBudget(cfg), 0, {}
        while steps < 120:
            steps += n_envs
            budget.add(n_envs, steps, replay_size=steps)
            dues[steps] = budget.due
        return dues

    one, four = run(1), run(4)
    assert one[16] == 0 and one[19] == 0  # nothing before learning_starts + a round
    assert one[20] == four[20] == 3 and one[120] == four[120] == 3 * ((120 - 16) // 4)
    assert all(one[s] == four[s] for s in four)
    assert UpdateBudget(cfg, due=7).due == 7


def test_update_budget_waits_for_a_batch_in_the_replay():
    budget = UpdateBudget(_cfg(learning_starts=0, batch_size=8, train_freq=1))
    assert budget.add(4, 4, replay_size=4) == 0  # fewer transitions than a batch
    assert budget.add(4, 8, replay_size=8) == 4


# --- the --policy-ema average ----------------------------------------------------------------
def test_policy_ema_averages_the_online_weights_after_every_update():
    torch.manual_seed(0)
    off = Learner(_cfg(), 4, 3)
    assert off.policy_net is off.q_net and "q_net_policy" not in off.state_dict()
    learner = Learner(_cfg(policy_ema=0.25), 4, 3)
    assert learner.policy_net is not learner.q_net
    avg = [p.clone() for p in learner.q_net.parameters()]  # starts at the online weights
    for k in range(3):
        learner.update(_batch(k))
        avg = [0.75 * a + 0.25 * p for a, p in zip(avg, learner.q_net.parameters(), strict=True)]
    for got, want in zip(learner.policy_net.parameters(), avg, strict=True):
        torch.testing.assert_close(got, want)
        assert not got.requires_grad
    # the average moved away from the online net (the test would pass vacuously otherwise)
    assert not torch.equal(next(learner.policy_net.parameters()), next(learner.q_net.parameters()))


def test_policy_ema_state_round_trip_and_older_states():
    torch.manual_seed(0)
    a = Learner(_cfg(policy_ema=0.1), 4, 3)
    for k in range(4):
        a.update(_batch(k))
    b = Learner(_cfg(policy_ema=0.1), 4, 3)
    b.load_state_dict(a.state_dict())
    for k in range(4, 7):
        a.update(_batch(k))
        b.update(_batch(k))
    for pa, pb in zip(a.policy_net.parameters(), b.policy_net.parameters(), strict=True):
        assert torch.equal(pa, pb)
    # a state without an average (a run that had it off) starts it from the online weights
    state = a.state_dict()
    del state["q_net_policy"]
    c = Learner(_cfg(policy_ema=0.1), 4, 3)
    c.load_state_dict(state)
    for pc, pq in zip(c.policy_net.parameters(), c.q_net.parameters(), strict=True):
        assert torch.equal(pc, pq)


@pytest.mark.parametrize("bad", [-0.1, 1.0, float("nan")])
def test_policy_ema_out_of_range_is_a_clear_error(bad):
    with pytest.raises(ValueError, match="policy_ema"):
        _cfg(policy_ema=bad).validate()


@pytest.mark.parametrize("flush", [True, False])
def test_flush_denormal_only_inside_the_gradient_step(flush):
    if not torch.set_flush_denormal(False):
        pytest.skip("this CPU has no flush-to-zero mode")
    torch.manual_seed(0)
    learner = Learner(_cfg(flush_denormal=flush), 4, 3)
    b = _batch()
    b["actions"][:] = 0  # the output biases of actions 1 and 2 get exactly zero gradient
    learner.update(b)
    bias = learner.q_net.net[-1].bias
    v = learner.optimizer.state[bias]["exp_avg_sq"]
    v[1:] = 1e-39  # a denormal second moment, as a dead unit's decays into
    learner.update(b)
    if flush:
        assert torch.all(v[1:] == 0)  # flushed to zero within the step
    else:
        assert torch.all((v[1:] > 0) & (v[1:] < 1.2e-38))  # IEEE: it stays denormal
    # outside the step the thread computes with denormals as before (the env's physics)
    assert (torch.tensor([1e-39]) * 1.0).item() > 0
