"""The synchronous loop is deterministic across a resume: one checkpoint, the same future."""

import shutil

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
