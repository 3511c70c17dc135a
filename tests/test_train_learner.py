"""Replay buffer, target sync, and the DQN / Double DQN Bellman targets on hand-made numbers."""

import numpy as np
import pytest
import torch
from mjdrive.train.q_network import QNetwork, sync_target, td_target
from mjdrive.train.replay_buffer import ReplayBuffer
from torch import nn


def _add(buf, values):
    v = np.asarray(values, dtype=np.float32)
    buf.add(np.repeat(v[:, None], buf.obs_dim, 1), v.astype(np.uint8), v,
            np.repeat(v[:, None] + 0.5, buf.obs_dim, 1), v % 2 == 0)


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
