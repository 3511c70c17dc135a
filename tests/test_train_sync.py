"""The synchronous loop is deterministic across a resume: one checkpoint, the same future."""

import shutil

import torch
from helpers import TINY_TRAIN, make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig

from mjdrive import run_folder

BASE = {**TINY_TRAIN, "tensorboard": False, "n_step": 2}


def test_resuming_one_checkpoint_twice_gives_the_same_run(tmp_path):
    dqn.train(
        TrainConfig(name="a", runs_dir=str(tmp_path), max_episodes=15, **BASE), env_fn=make_standin
    )
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    for name in ("a", "b"):
        cfg = TrainConfig(name=name, runs_dir=str(tmp_path), max_episodes=30, **BASE)
        dqn.train(cfg, resume=True, env_fn=make_standin)

    def rows(name, f):
        return [
            {k: v for k, v in r.items() if k != "wall_time"}
            for r in run_folder.read_rows(tmp_path / name / f)
        ]

    for f in (run_folder.METRICS, run_folder.EVAL):
        assert rows("a", f) == rows("b", f)
    assert [int(r["episode"]) for r in rows("a", run_folder.METRICS)] == list(range(1, 31))


def test_policy_ema_run_evaluates_and_keeps_the_average(tmp_path, monkeypatch):
    from mjdrive.train.policies.training_eval import Evaluator
    from mjdrive.train.runs.checkpoint import load_checkpoint

    seen = []
    evaluate = Evaluator.evaluate

    def spy(self, q_net, *a, **kw):
        seen.append({k: v.clone() for k, v in q_net.state_dict().items()})
        return evaluate(self, q_net, *a, **kw)

    monkeypatch.setattr(Evaluator, "evaluate", spy)
    cfg = TrainConfig(name="e", runs_dir=str(tmp_path), max_episodes=10, policy_ema=0.05, **BASE)
    dqn.train(cfg, env_fn=make_standin)
    ck = load_checkpoint(tmp_path / "e" / run_folder.CHECKPOINT)
    assert len(seen) == 2  # episodes 5 and 10; no update between the last one and the end
    for k, v in ck["q_net_policy"].items():
        assert torch.equal(seen[-1][k], v)
    assert any(not torch.equal(ck["q_net"][k], v) for k, v in ck["q_net_policy"].items())
    best = load_checkpoint(tmp_path / "e" / run_folder.BEST)
    assert any(all(torch.equal(best["q_net"][k], s[k]) for k in s) for s in seen)
    # mjdrive-eval / export / ship of the checkpoint take the policy the run evaluated
    from mjdrive.train.policies.torch_policy import load_policy

    policy = load_policy(tmp_path / "e" / run_folder.CHECKPOINT)
    for k, v in policy.q_net.state_dict().items():
        assert torch.equal(v, ck["q_net_policy"][k])
    assert policy.meta["weights"] == "q_net_policy"
