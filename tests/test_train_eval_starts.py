"""--eval-starts and --best-by: the same start points every evaluation, best.pt chosen by them."""

import csv
import json

import numpy as np
import pytest
from helpers import StandInTrack
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import load_checkpoint
from mjdrive.train.study.summary import summarize_run

from mjdrive import run_folder, seeds

TINY = dict(
    num_envs=2,
    hidden=(16,),
    buffer_size=3000,
    learning_starts=64,
    batch_size=32,
    exploration_episodes=2,
    eps_k_max=12,
    max_episodes=16,
    eval_every=4,
    checkpoint_every=4,
    progress=False,
    tensorboard=False,
    seed=5,
)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _recording_env_fn(starts_log: list):
    """The stand-in, where the --eval-starts envs log the start of every evaluation drive (the
    resets with a seed; the autoresets after a drive are not drives)."""

    def env_fn(start, seed):
        env = StandInTrack(start, seed)
        base = TINY["seed"] + seeds.EVAL_STARTS
        if start == "dynamic" and base <= seed < base + 3:
            reset = env.reset

            def logged_reset(**kw):
                out = reset(**kw)
                if kw.get("seed") is not None:
                    starts_log.append(env._start_s)
                return out

            env.reset = logged_reset
        return env

    return env_fn


def test_eval_starts_are_the_same_points_every_evaluation(tmp_path):
    log: list = []
    cfg = TrainConfig(name="r", runs_dir=str(tmp_path), eval_starts=3, **TINY)
    dqn.train(cfg, env_fn=_recording_env_fn(log))
    rows = _rows(tmp_path / "r" / "eval.csv")
    assert len(rows) == 4 and len(log) == 4 * 3
    per_eval = np.array(log).reshape(4, 3)
    assert (per_eval == per_eval[0]).all()  # rewound before each evaluation
    assert len(set(per_eval[0])) == 3  # three different points
    for r in rows:
        assert 0.0 <= float(r["starts_distance"]) <= 60.0
        assert 0 <= int(r["starts_completed"]) <= 3
    # the study's aggregation reads the wider eval.csv as before
    s = summarize_run(tmp_path / "r")
    assert s["evals"] == 4
    assert s["max_distance"] == pytest.approx(max(float(r["distance"]) for r in rows), rel=1e-5)


def test_eval_starts_off_keeps_the_old_eval_csv(tmp_path):
    dqn.train(TrainConfig(name="r", runs_dir=str(tmp_path), **TINY), env_fn=_recording_env_fn([]))
    with open(tmp_path / "r" / "eval.csv") as f:
        assert next(csv.reader(f)) == run_folder.EVAL_COLUMNS


def test_best_by_starts_keeps_the_eval_with_the_best_drives(tmp_path):
    cfg = TrainConfig(
        name="r",
        runs_dir=str(tmp_path),
        eval_starts=3,
        best_by="starts",
        **{**TINY, "max_episodes": 40},
    )
    dqn.train(cfg, env_fn=_recording_env_fn([]))
    rows = _rows(tmp_path / "r" / "eval.csv")

    def key(r):
        mean = (float(r["distance"]) + 3 * float(r["starts_distance"])) / 4
        return (int(r["completed"]), int(r["starts_completed"]), mean)

    top = max(rows, key=key)
    best = load_checkpoint(tmp_path / "r" / "best.pt")["eval"]
    assert best["episode"] == int(top["episode"])
    assert best["starts_distance"] == pytest.approx(float(top["starts_distance"]), rel=1e-5)


def test_changing_eval_starts_on_resume_is_a_clear_error(tmp_path):
    cfg = TrainConfig(name="r", runs_dir=str(tmp_path), **{**TINY, "max_episodes": 8})
    dqn.train(cfg, env_fn=_recording_env_fn([]))
    cfg.max_episodes, cfg.eval_starts = 12, 2
    with pytest.raises(ValueError, match="eval.csv.*--eval-starts.*--resume"):
        dqn.train(cfg, resume=True, env_fn=_recording_env_fn([]))
    saved = json.loads((tmp_path / "r" / "config.json").read_text())
    assert saved["eval_starts"] == 0  # the refused resume left the run as it was


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(best_by="median"), "'best_by'.*fixed.*starts"),
        (dict(best_by="starts"), "'best_by'.*--eval-starts"),
        (dict(best_by="starts", eval_starts=3, eval_every=0), "'best_by'.*--eval-every"),
        (dict(eval_starts=-1), "'eval_starts'.*>= 0"),
    ],
)
def test_bad_eval_starts_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**kw).validate()
