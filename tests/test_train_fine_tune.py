"""Learning-rate decay and --init-from on tiny stand-in runs."""

import pytest
import torch
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.agent.schedules import linear_lr
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import CheckpointError, load_checkpoint

# num_envs == train_freq: one gradient step after every lockstep env step, so the last
# update saw the run's final env-step count.
TINY = dict(
    num_envs=2,
    train_freq=2,
    hidden=(16,),
    buffer_size=2000,
    learning_starts=64,
    batch_size=32,
    exploration_episodes=2,
    eps_k_max=10,
    eval_every=2,
    checkpoint_every=2,
    progress=False,
    tensorboard=False,
)


def _lr(run):
    return load_checkpoint(run / "checkpoint.pt")["optimizer"]["param_groups"][0]["lr"]


def test_lr_decay_sets_the_rate_from_env_steps(tmp_path):
    mid = TrainConfig(
        name="mid",
        runs_dir=str(tmp_path),
        max_episodes=6,
        lr=1e-3,
        lr_final=1e-4,
        lr_decay_start=50,
        lr_decay_steps=100_000,
        **TINY,
    )
    r = dqn.train(mid, env_fn=make_standin)
    want = linear_lr(r["env_steps"], lr=1e-3, lr_final=1e-4, start=50, steps=100_000)
    assert 1e-4 < want < 1e-3
    assert _lr(tmp_path / "mid") == pytest.approx(want)

    end = TrainConfig(
        name="end",
        runs_dir=str(tmp_path),
        max_episodes=6,
        lr=1e-3,
        lr_final=1e-4,
        lr_decay_start=0,
        lr_decay_steps=10,
        **TINY,
    )
    dqn.train(end, env_fn=make_standin)
    assert _lr(tmp_path / "end") == pytest.approx(1e-4)

    const = TrainConfig(
        name="const", runs_dir=str(tmp_path), max_episodes=6, lr=1e-3, lr_decay_steps=0, **TINY
    )
    dqn.train(const, env_fn=make_standin)
    assert _lr(tmp_path / "const") == pytest.approx(1e-3)


def test_init_from_starts_with_the_given_weights(tmp_path):
    src = TrainConfig(name="src", runs_dir=str(tmp_path), max_episodes=6, seed=1, **TINY)
    dqn.train(src, env_fn=make_standin)
    weights = load_checkpoint(tmp_path / "src" / "best.pt")["q_net"]

    # no gradient step (learning_starts beyond the run): the weights must come through as is
    ft = TrainConfig(
        name="ft",
        runs_dir=str(tmp_path),
        max_episodes=2,
        seed=2,
        init_from=str(tmp_path / "src" / "best.pt"),
        **{**TINY, "learning_starts": 10**6},
    )
    r = dqn.train(ft, env_fn=make_standin)
    assert r["updates"] == 0
    got = load_checkpoint(tmp_path / "ft" / "checkpoint.pt")
    for name, tensor in weights.items():
        assert torch.equal(got["q_net"][name], tensor)
        assert torch.equal(got["q_net_target"][name], tensor)

    fresh = TrainConfig(
        name="fresh",
        runs_dir=str(tmp_path),
        max_episodes=2,
        seed=2,
        **{**TINY, "learning_starts": 10**6},
    )
    dqn.train(fresh, env_fn=make_standin)
    other = load_checkpoint(tmp_path / "fresh" / "checkpoint.pt")["q_net"]
    assert any(not torch.equal(other[n], t) for n, t in weights.items())


def test_init_from_other_widths_is_a_clear_error(tmp_path):
    src = TrainConfig(name="src", runs_dir=str(tmp_path), max_episodes=2, **TINY)
    dqn.train(src, env_fn=make_standin)
    bad = TrainConfig(
        name="bad",
        runs_dir=str(tmp_path),
        max_episodes=2,
        init_from=str(tmp_path / "src" / "best.pt"),
        **{**TINY, "hidden": (8,)},
    )
    with pytest.raises(CheckpointError, match="hidden"):
        dqn.train(bad, env_fn=make_standin)


def test_init_from_a_missing_file_is_a_clear_error_and_resume_does_not_need_it(tmp_path):
    missing = TrainConfig(
        name="m",
        runs_dir=str(tmp_path),
        max_episodes=2,
        init_from=str(tmp_path / "nope.pt"),
        **TINY,
    )
    with pytest.raises(CheckpointError, match="nope.pt does not exist"):
        dqn.train(missing, env_fn=make_standin)

    src = TrainConfig(name="src", runs_dir=str(tmp_path), max_episodes=2, **TINY)
    dqn.train(src, env_fn=make_standin)
    (tmp_path / "copy.pt").write_bytes((tmp_path / "src" / "best.pt").read_bytes())
    ft = TrainConfig(
        name="ft",
        runs_dir=str(tmp_path),
        max_episodes=2,
        init_from=str(tmp_path / "copy.pt"),
        **TINY,
    )
    dqn.train(ft, env_fn=make_standin)
    (tmp_path / "copy.pt").unlink()  # the resumed run has its own weights
    r = dqn.train(
        TrainConfig(**{**ft.to_dict(), "max_episodes": 4}), resume=True, env_fn=make_standin
    )
    assert r["episodes"] == 4


def test_fine_tune_lr_caps_the_schedule_in_the_fine_tuning_phase():
    from mjdrive.train.agent.learner import Learner

    cfg = TrainConfig(
        lr=1e-3, lr_final=1e-4, lr_decay_start=0, lr_decay_steps=1000, fine_tune_lr=3e-4, **TINY
    )
    learner = Learner(cfg, 4, 3)
    assert learner.set_lr(0) == pytest.approx(1e-3)
    assert learner.set_lr(0, fine_tune=True) == pytest.approx(3e-4)
    assert learner.set_lr(900, fine_tune=True) == pytest.approx(1.9e-4)  # the decay is lower
    plain = Learner(TrainConfig(lr=1e-3, lr_decay_steps=0, fine_tune_lr=1e-5, **TINY), 4, 3)
    assert plain.set_lr(10**6) == pytest.approx(1e-3)
    assert plain.set_lr(10**6, fine_tune=True) == pytest.approx(1e-5)
    with pytest.raises(ValueError, match="fine_tune_lr"):
        TrainConfig(fine_tune_lr=-1.0, **TINY).validate()


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_fine_tune_lr_applies_from_the_first_traversal(tmp_path, monkeypatch, mode):
    from mjdrive.train.policies.training_eval import Evaluator

    evaluate = Evaluator.evaluate

    def first_eval_completes(self, q_net, device="cpu", episode=0):
        s, results = evaluate(self, q_net, device, episode)
        return {**s, "completed": 1}, results  # a stand-in "traversal" at the first eval

    monkeypatch.setattr(Evaluator, "evaluate", first_eval_completes)
    cfg = TrainConfig(
        name=mode,
        runs_dir=str(tmp_path),
        max_episodes=8,
        mode=mode,
        async_learner="thread",
        lr=1e-3,
        lr_decay_steps=0,
        fine_tune_lr=2e-5,
        **TINY,
    )
    r = dqn.train(cfg, env_fn=make_standin)
    assert r["first_traversal_episode"] == 2
    assert _lr(tmp_path / mode) == pytest.approx(2e-5)
    # the first traversal's policy is kept apart from best.pt, which moves on
    first = load_checkpoint(tmp_path / mode / "first_traversal.pt")
    assert first["eval"]["episode"] == 2 and first["eval"]["completed"] == 1
    assert first["counters"]["episodes"] == 2


def test_fine_tune_policy_ema_slows_the_average_in_the_fine_tuning_phase():
    from mjdrive.train.agent.learner import Learner

    cfg = TrainConfig(policy_ema=0.5, fine_tune_policy_ema=0.1, lr_decay_steps=0, **TINY)
    cfg.validate()
    learner = Learner(cfg, 4, 3)
    assert learner.policy_ema_rate() == 0.5
    assert learner.policy_ema_rate(fine_tune=True) == 0.1
    rng = torch.Generator().manual_seed(0)
    batch = {
        "obs": torch.randn(32, 4, generator=rng).numpy(),
        "actions": torch.randint(0, 3, (32,), generator=rng).numpy(),
        "rewards": torch.randn(32, generator=rng).numpy(),
        "next_obs": torch.randn(32, 4, generator=rng).numpy(),
        "dones": torch.zeros(32).numpy(),
    }
    before = [p.clone() for p in learner.q_net_policy.parameters()]
    learner.update(batch, fine_tune=True)
    # the average moved a tenth of the way to the online weights, not half of it
    for avg, old, online in zip(
        learner.q_net_policy.parameters(), before, learner.q_net.parameters(), strict=True
    ):
        torch.testing.assert_close(avg, old + 0.1 * (online - old))
    with pytest.raises(ValueError, match="fine_tune_policy_ema.*--policy-ema"):
        TrainConfig(fine_tune_policy_ema=1e-5, **TINY).validate()
    with pytest.raises(ValueError, match="fine_tune_policy_ema"):
        TrainConfig(policy_ema=1e-4, fine_tune_policy_ema=2.0, **TINY).validate()
