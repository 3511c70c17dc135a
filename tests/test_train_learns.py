"""A short, seeded training run learns: its greedy distance beats a random policy.

On the real ``oval`` track (174 m loop, 4 m corridor): 40 000 env steps (~600 episodes, about
50 s on an idle 2-core machine). Training runs repeat exactly on one CPU model but not across
models (torch's CPU kernels differ), so the budget leaves margin: 24 000 steps were enough on
an Intel VM and not on an AMD one. A uniformly random policy averages ~5 m before hitting a
wall; the kept best model must drive at least 2x that and at least 25 m (driving straight to
the first bend is ~47 m; it has to learn to accelerate and stay between the walls). Reward
magnitudes are scaled for the short budget (collision -10, checkpoint +5) through
``task_kwargs``, as a user would. On the stand-in corridor the agent must reach the goal.
"""

import numpy as np
import pytest
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig
from mjdrive.train.policies.torch_policy import evaluate_policy, load_policy

# Tuned with the plain learner (Huber, 1-step, constant lr), given explicitly: the trainer's
# defaults are the paper-track study's.
FAST = dict(
    num_envs=4,
    hidden=(64, 64),
    lr=1e-3,
    lr_decay_steps=0,
    loss="huber",
    n_step=1,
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
    eval_every=20,
    checkpoint_every=100,
    progress=False,
    tensorboard=False,
)


class _Random:
    def __init__(self, seed):
        self.rng = np.random.default_rng(seed)

    def __call__(self, obs):
        return int(self.rng.integers(7))


@pytest.mark.slow
def test_short_run_on_oval_beats_random(tmp_path):
    task_kwargs = {"collision_penalty": -10.0, "checkpoint_reward": 5.0}
    cfg = TrainConfig(
        name="oval",
        runs_dir=str(tmp_path),
        track="oval",
        seed=0,
        task_kwargs=task_kwargs,
        max_env_steps=40_000,
        **FAST,
    )
    result = dqn.train(cfg)
    rand = evaluate_policy(
        _Random(0), track="oval", episodes=20, task_kwargs=task_kwargs, trajectory=False
    )
    random_mean = float(np.mean([r["distance"] for r in rand]))
    policy = load_policy(tmp_path / "oval" / "best.pt")
    greedy = evaluate_policy(policy, track="oval", episodes=1, task_kwargs=task_kwargs)[0]
    print(
        f"random mean {random_mean:.1f} m, trained greedy {greedy['distance']:.1f} m "
        f"({result['episodes']} episodes, {result['updates']} updates)"
    )
    assert random_mean < 12.0
    assert greedy["distance"] == pytest.approx(result["best_eval"]["distance"])
    assert greedy["distance"] >= max(2.0 * random_mean, 25.0)


@pytest.mark.slow
def test_short_run_on_standin_reaches_goal(tmp_path):
    cfg = TrainConfig(
        name="standin",
        runs_dir=str(tmp_path),
        track="standin",
        seed=0,
        max_env_steps=12_000,
        **FAST,
    )
    result = dqn.train(cfg, env_fn=make_standin)
    assert result["best_eval"]["completed"]
    assert result["first_traversal_episode"] is not None
