"""The Actor on its own: epsilon-greedy steps of a vector env of stand-ins into a replay buffer."""

import copy

import numpy as np
import pytest
import torch
from helpers import StandInTrack, make_standin
from mjdrive.train.actor_learner.actor import Actor
from mjdrive.train.actor_learner.envs import get_env_rng_states, make_vector_env, set_env_rng_states
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.agent.replay_buffer import ReplayBuffer

from mjdrive.rules import TERMS as REWARD_TERMS


def _actor(
    n_envs=3, n_step=1, reward_scale=1.0, seed=0, q_net=None, capacity=10_000, numpy_greedy=False
):
    envs = make_vector_env(make_standin, "dynamic", n_envs, seed)
    q_net = q_net or QNetwork(10, 7, (8,))
    replay = ReplayBuffer(capacity, 10, seed=0)
    actor = Actor(
        envs,
        q_net,
        replay,
        explore_rng=np.random.default_rng(seed),
        n_step=n_step,
        gamma=0.9,
        reward_scale=reward_scale,
        numpy_greedy=numpy_greedy,
    )
    return actor, replay


def _prefers(action: int) -> QNetwork:
    """A Q-network whose greedy action is ``action`` everywhere."""
    q = QNetwork(10, 7, (8,))
    with torch.no_grad():
        for p in q.parameters():
            p.zero_()
        q.net[-1].bias[action] = 1.0
    return q


def test_random_actor_matches_single_envs_driven_by_the_same_actions():
    actor, replay = _actor(n_envs=3, seed=4)
    actor.reset(eps=1.0)
    singles = [StandInTrack("dynamic", 4 + i) for i in range(3)]
    obs = np.stack([e.reset()[0] for e in singles])
    np.testing.assert_array_equal(actor.obs, obs)
    rets, lens = np.zeros(3), np.zeros(3, int)
    terms = np.zeros((3, len(REWARD_TERMS)))
    ended = []
    for _ in range(300):
        before = replay.pos
        finished = actor.step()
        acts = replay.actions[before : replay.pos]
        assert len(acts) == 3
        for i, env in enumerate(singles):
            o, r, term, trunc, info = env.step(int(acts[i]))
            rets[i] += r
            lens[i] += 1
            terms[i] += [info[n] for n in REWARD_TERMS]
            np.testing.assert_array_equal(replay.next_obs[before + i], o)  # the final obs
            assert replay.dones[before + i] == term
            if term or trunc:
                ep = next(e for e in finished if e.env == i)
                assert ep.ret == pytest.approx(rets[i]) and ep.length == lens[i]
                assert ep.terms == pytest.approx(dict(zip(REWARD_TERMS, terms[i], strict=True)))
                assert ep.info["distance"] == pytest.approx(info["distance"])
                assert ep.epsilon == 1.0
                ended.append(i)
                o, _ = env.reset()
                rets[i], lens[i], terms[i] = 0.0, 0, 0.0
            np.testing.assert_array_equal(actor.obs[i], o)  # the reset obs goes on
        assert len(finished) == len({e.env for e in finished})
    assert len(ended) > 10


def test_greedy_actor_takes_the_networks_action():
    actor, replay = _actor(q_net=_prefers(3))
    actor.reset(eps=0.0)
    for _ in range(20):
        actor.step()
    assert len(replay) == 60 and set(replay.actions[:60].tolist()) == {3}
    actor.ep_eps[:] = 1.0
    for _ in range(20):
        actor.step()
    assert len(set(replay.actions[60:120].tolist())) > 3


def test_numpy_greedy_actions_are_torchs_and_follow_in_place_weight_copies():
    # the actor-learner's actor: numpy on views of the weights, which a pull copies into
    torch.manual_seed(0)
    q = QNetwork(10, 7, (64, 64))
    runs = {}
    for numpy_greedy in (False, True):
        actor, replay = _actor(seed=2, q_net=copy.deepcopy(q), numpy_greedy=numpy_greedy)
        actor.reset(eps=0.0)
        for k in range(120):
            if k == 60:  # new weights arrive the way SharedWeights.pull hands them over
                with torch.no_grad():
                    for p in actor.q_net.parameters():
                        p.mul_(-1.5)
            actor.step()
        runs[numpy_greedy] = replay.actions[: replay.pos].copy()
    np.testing.assert_array_equal(runs[True], runs[False])
    assert set(runs[True][: 60 * 3]) != set(runs[True][60 * 3 :])  # the new weights acted
    x = np.random.default_rng(1).random((256, 10), dtype=np.float32)
    with torch.no_grad():
        np.testing.assert_array_equal(q.greedy_numpy(x), q(torch.from_numpy(x)).argmax(1).numpy())
    with pytest.raises(RuntimeError, match="float32 weights on the CPU"):
        QNetwork(10, 7, (8,)).double().greedy_numpy(x)


def test_each_env_keeps_the_epsilon_its_episode_started_with():
    actor, _ = _actor(n_envs=2)
    actor.reset(eps=0.5)
    actor.ep_eps[1] = 0.25
    seen = {}
    while len(seen) < 2:
        for ep in actor.step():
            seen.setdefault(ep.env, ep.epsilon)
    assert seen == {0: 0.5, 1: 0.25}


def test_n_step_returns_and_reward_scale_go_into_the_replay():
    actor, replay = _actor(n_envs=1, n_step=3, reward_scale=0.5, seed=2)
    actor.reset(eps=1.0)
    rewards, done = [], False
    while not done:
        before = len(replay)
        finished = actor.step()
        rewards.append(replay.rewards[before : len(replay)].copy())
        done = bool(finished)
    stored = np.concatenate(rewards)
    ep = finished[0]
    assert ep.length >= 3 and len(stored) == ep.length  # terminated: the queue is flushed
    # replay the same seed by hand: n-step returns of the scaled rewards
    env = StandInTrack("dynamic", 2)
    env.reset()
    raw = []
    for a in replay.actions[: ep.length]:
        raw.append(env.step(int(a))[1])
    scaled = np.float32(0.5) * np.asarray(raw, dtype=np.float32)
    want = [
        sum(0.9**k * scaled[t + k] for k in range(min(3, len(raw) - t))) for t in range(len(raw))
    ]
    np.testing.assert_allclose(stored, want, rtol=1e-5)
    assert ep.ret == pytest.approx(sum(raw))  # metrics stay in the env's units
    assert replay.dones[len(raw) - 1] and not replay.dones[0]


def test_env_rng_states_round_trip_the_start_draws():
    a = make_vector_env(make_standin, "dynamic", 2, 9)
    a.reset()
    saved = get_env_rng_states(a)
    first = a.reset()[0]
    b = make_vector_env(make_standin, "dynamic", 2, 100)
    set_env_rng_states(b, saved)
    np.testing.assert_array_equal(b.reset()[0], first)


@pytest.mark.slow
def test_training_on_the_vector_env_equals_training_on_single_envs(tmp_path):
    """The run's TrackVectorEnv and a SyncVectorEnv of single mjdrive envs: the same run."""
    from mjdrive.train import dqn
    from mjdrive.train.actor_learner.envs import default_env_fn
    from mjdrive.train.config import TrainConfig

    from mjdrive import run_folder

    kw = dict(
        runs_dir=str(tmp_path),
        track="oval",
        start="dynamic",
        num_envs=2,
        hidden=(16,),
        learning_starts=50,
        batch_size=16,
        buffer_size=2000,
        exploration_episodes=2,
        eps_k_max=10,
        eval_every=3,
        checkpoint_every=3,
        max_episodes=6,
        progress=False,
        tensorboard=False,
        seed=2,
        env_threads=2,
    )
    dqn.train(TrainConfig(name="vec", **kw))
    cfg = TrainConfig(name="single", **kw)
    dqn.train(cfg, env_fn=default_env_fn(cfg))

    def rows(name, f):
        return [
            {k: v for k, v in r.items() if k != "wall_time"}
            for r in run_folder.read_rows(tmp_path / name / f)
        ]

    for f in (run_folder.METRICS, run_folder.EVAL):
        assert rows("vec", f) == rows("single", f) and rows("vec", f)
