"""The trainer on any Gymnasium env: ``--env-id`` + ``--env-kwargs``, per-episode logging from
the env's ``info``, evaluation reduced to return and length, and a clear refusal of the spaces
a DQN cannot drive."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from mjdrive.train import TrainConfig, train
from mjdrive.train.policies.eval_command import main as eval_main

from mjdrive.run_folder import GYM_EVAL_COLUMNS

#: A budget that ends a CartPole run in a few seconds, evaluating along the way.
TINY = dict(
    max_env_steps=500,
    learning_starts=100,
    batch_size=32,
    buffer_size=5_000,
    hidden=(32,),
    eval_every=5,
    eval_episodes=2,
    num_envs=2,
    tensorboard=False,
    progress=False,
)


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _assert_run_folder(run: Path) -> None:
    for name in ("config.json", "metrics.csv", "eval.csv", "checkpoint.pt", "best.pt"):
        assert (run / name).is_file(), name
    assert not (run / "eval_trajectory_best.npz").exists()  # no track, no trajectory
    metrics = _rows(run / "metrics.csv")
    assert metrics and list(metrics[0])[:4] == ["episode", "env_steps", "return", "length"]
    assert [int(r["episode"]) for r in metrics] == list(range(1, len(metrics) + 1))
    assert all(float(r["return"]) == int(r["length"]) > 0 for r in metrics)  # CartPole: +1
    evals = _rows(run / "eval.csv")
    assert evals and list(evals[0]) == GYM_EVAL_COLUMNS


def test_cartpole_trains_and_evaluates(tmp_path, capsys):
    cfg = TrainConfig(env_id="CartPole-v1", runs_dir=str(tmp_path), seed=1, **TINY)
    result = train(cfg)
    run = Path(result["run_dir"])
    assert run.name == "CartPole-v1-s1" and result["env_steps"] >= 500
    assert result["best_eval"] is not None and "return" in result["best_eval"]
    _assert_run_folder(run)
    capsys.readouterr()
    assert eval_main(["--checkpoint", str(run), "--episodes", "2"]) == 0
    out = capsys.readouterr().out
    assert "episode 2: return" in out and "CartPole-v1: mean return" in out
    assert eval_main(["--checkpoint", str(run), "--video", "x.mp4"]) == 2


def test_the_same_seed_repeats_a_cartpole_run(tmp_path):
    runs = []
    for name in ("a", "b"):
        cfg = TrainConfig(env_id="CartPole-v1", runs_dir=str(tmp_path), name=name, **TINY)
        train(cfg)
        rows = _rows(tmp_path / name / "metrics.csv")
        runs.append([{k: v for k, v in r.items() if k != "wall_time"} for r in rows])
    assert runs[0] == runs[1]


@pytest.mark.parametrize(
    ("env_id", "space", "fix"),
    [
        ("Pendulum-v1", "Box(-2.0, 2.0, (1,), float32)", "DiscretizeAction"),
        ("FrozenLake-v1", "Discrete(16)", "FlattenObservation"),
    ],
)
def test_spaces_a_dqn_cannot_drive_are_refused(tmp_path, env_id, space, fix):
    cfg = TrainConfig(env_id=env_id, runs_dir=str(tmp_path), **TINY)
    with pytest.raises(ValueError) as err:
        train(cfg)
    msg = str(err.value)
    assert env_id in msg and space in msg and fix in msg
    assert not list(tmp_path.iterdir()), "a refused env must leave no run folder"


def test_mjdrive_only_options_and_stray_kwargs_are_refused():
    with pytest.raises(ValueError, match="eval_starts"):
        TrainConfig(env_id="CartPole-v1", eval_starts=3).validate()
    with pytest.raises(ValueError, match="video_every"):
        TrainConfig(env_id="CartPole-v1", video_every=1).validate()
    with pytest.raises(ValueError, match="needs --env-id"):
        TrainConfig(env_kwargs={"max_episode_steps": 10}).validate()
    with pytest.raises(ValueError, match="registered id"):
        train(TrainConfig(env_id="NoSuchEnv-v0", **TINY))


class _TermsEnv(gym.Env):
    """A 5-step env that reports two reward terms per step and numeric info at the end."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
    action_space = gym.spaces.Discrete(2)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(3, np.float32), {}

    def step(self, action):
        self.t += 1
        info = {"r_speed": 0.5, "r_penalty": -float(action), "note": "text", "gap": self.t * 2.0}
        obs = np.full(3, self.t / 10, np.float32)
        return obs, 0.5 - float(action), self.t == 5, False, info


def test_what_an_episode_logs_comes_from_the_env_info(tmp_path):
    gym.register("TermsToy-v0", entry_point=_TermsEnv)
    cfg = TrainConfig(env_id="TermsToy-v0", runs_dir=str(tmp_path), **{**TINY, "max_env_steps": 60})
    train(cfg)
    rows = _rows(tmp_path / "TermsToy-v0-s0" / "metrics.csv")
    assert list(rows[0]) == [
        "episode",
        "env_steps",
        "return",
        "length",
        "r_speed",
        "r_penalty",
        "gap",
        "epsilon",
        "wall_time",
    ]
    for r in rows:
        assert float(r["r_speed"]) == 2.5 and float(r["gap"]) == 10.0
        assert float(r["r_speed"]) + float(r["r_penalty"]) == pytest.approx(float(r["return"]))


def test_env_kwargs_reach_gymnasium_make(tmp_path):
    cfg = TrainConfig(
        env_id="CartPole-v1",
        env_kwargs={"max_episode_steps": 7},
        runs_dir=str(tmp_path),
        **{**TINY, "max_env_steps": 200},
    )
    train(cfg)
    lengths = [int(r["length"]) for r in _rows(tmp_path / "CartPole-v1-s0" / "metrics.csv")]
    assert max(lengths) <= 7


def _cli(name: str) -> list[str]:
    """The console script ``name`` beside this Python, else its ``python -m`` module."""
    exe = shutil.which(name, path=os.path.dirname(sys.executable))
    module = {
        "mjdrive-train": "mjdrive.train.dqn",
        "mjdrive-eval": "mjdrive.train.policies.eval_command",
    }
    return [exe] if exe else [sys.executable, "-m", module[name]]


@pytest.mark.slow
def test_cli_trains_cartpole_for_20000_steps_and_evaluates_it(tmp_path):
    train_cmd = [
        *_cli("mjdrive-train"),
        "--env-id",
        "CartPole-v1",
        "--max-env-steps",
        "20000",
        "--runs-dir",
        str(tmp_path),
        "--no-progress",
    ]
    r = subprocess.run(train_cmd, capture_output=True, text=True, timeout=900)
    assert r.returncode == 0, r.stdout + r.stderr
    run = tmp_path / "CartPole-v1-s0"
    _assert_run_folder(run)
    assert "20000 env steps" in r.stdout, r.stdout
    ev = subprocess.run(
        [*_cli("mjdrive-eval"), "--checkpoint", str(run), "--episodes", "3", "--json"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert ev.returncode == 0, ev.stdout + ev.stderr
    lines = ev.stdout.strip().splitlines()
    assert len(lines) == 3 and all('"return"' in line for line in lines)


def test_a_cartpole_run_resumes_and_its_episodes_stay_contiguous(tmp_path):
    cfg = TrainConfig(
        env_id="CartPole-v1", runs_dir=str(tmp_path), **{**TINY, "max_env_steps": 300}
    )
    train(cfg)
    cfg.max_env_steps = 600
    result = train(cfg, resume=True)
    assert result["env_steps"] >= 600
    rows = _rows(tmp_path / "CartPole-v1-s0" / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == list(range(1, len(rows) + 1))
