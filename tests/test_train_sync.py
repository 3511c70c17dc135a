"""The synchronous loop is deterministic across a resume: one checkpoint, the same future."""

import shutil

from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig

from mjdrive import run_folder

BASE = dict(
    num_envs=3,
    hidden=(32, 32),
    buffer_size=5000,
    learning_starts=100,
    batch_size=32,
    exploration_episodes=5,
    eps_k_max=40,
    train_freq=2,
    target_update_interval=50,
    eval_every=5,
    checkpoint_every=5,
    progress=False,
    tensorboard=False,
    seed=3,
    n_step=2,
)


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
