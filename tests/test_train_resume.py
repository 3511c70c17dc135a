"""Kill-and-resume: counters and CSVs continue with no gaps or duplicates; determinism."""

import csv
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from helpers import TINY_TRAIN, make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import load_checkpoint

from mjdrive.provenance import code_info
from mjdrive.run_folder import read_provenance

BASE = dict(TINY_TRAIN)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_resume_continues_without_gaps_or_duplicates(tmp_path):
    n = 15
    cfg = TrainConfig(name="r", runs_dir=str(tmp_path), max_episodes=n, **BASE)
    r1 = dqn.train(cfg, env_fn=make_standin)
    run = tmp_path / "r"
    saved = load_checkpoint(run / "checkpoint.pt")
    # by default the replay goes into the checkpoint: the resumed run learns from it (all but
    # the transitions still in the n-step queues of episodes in progress)
    pending = cfg.num_envs * (cfg.n_step - 1)
    assert r1["env_steps"] - pending <= saved["buffer"]["size"] <= r1["env_steps"]
    ck = saved["counters"]
    assert ck["episodes"] == n and ck["env_steps"] == r1["env_steps"] > 0
    assert ck["updates"] == r1["updates"] > 0
    # simulate a hard kill after the checkpoint: rows the checkpoint does not cover
    with open(run / "metrics.csv", "a") as f:
        for e in (n + 1, n + 2):
            f.write(f"{e},999999" + ",0" * 14 + "\n")
    with open(run / "eval.csv", "a") as f:
        f.write(f"{n + 5},999999,1,0,,0,0\n")

    cfg2 = TrainConfig(**{**cfg.to_dict(), "max_episodes": 2 * n})
    r2 = dqn.train(cfg2, resume=True, env_fn=make_standin)
    assert r2["episodes"] == 2 * n and r2["updates"] > r1["updates"]
    rows = _rows(run / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == list(range(1, 2 * n + 1))
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps) and 999999 not in steps
    assert int(rows[n]["env_steps"]) > r1["env_steps"]  # counters continued, not restarted
    wall = [float(r["wall_time"]) for r in rows]
    assert wall == sorted(wall)
    evals = [int(r["episode"]) for r in _rows(run / "eval.csv")]
    assert evals == list(range(5, 2 * n + 1, 5))
    assert sorted(os.listdir(run / "tb"))  # events written by both processes
    # provenance.json: one record per start, the resume's at the checkpoint's env step
    first, second = read_provenance(run)
    assert first["resumed_at_env_step"] is None
    assert second["resumed_at_env_step"] == r1["env_steps"]
    assert second["code"] == code_info() and second["machine"]["cpu_count"] == os.cpu_count()


def test_same_seed_same_run(tmp_path):
    def run(name):
        cfg = TrainConfig(
            name=name, runs_dir=str(tmp_path), max_episodes=12, **{**BASE, "tensorboard": False}
        )
        dqn.train(cfg, env_fn=make_standin)
        return [
            {k: v for k, v in r.items() if k != "wall_time"}
            for r in _rows(tmp_path / name / "metrics.csv")
        ]

    assert run("a") == run("b")


SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from helpers import make_standin
    from mjdrive.train import dqn
    from mjdrive.train.config import TrainConfig
    cfg = TrainConfig(name="sig", runs_dir={runs!r}, max_episodes=100000, **{base!r})
    resume = len(sys.argv) > 1
    if resume:
        cfg.max_episodes = int(sys.argv[1])
    r = dqn.train(cfg, resume=resume, env_fn=make_standin)
    sys.exit(130 if r["interrupted"] else 0)
""")


@pytest.mark.slow
def test_sigint_writes_final_checkpoint_then_resumes(tmp_path):
    script = tmp_path / "run.py"
    base = {**BASE, "checkpoint_every": 100000, "tensorboard": False}
    script.write_text(
        SCRIPT.format(tests=str(Path(__file__).parent), runs=str(tmp_path), base=base)
    )
    metrics = tmp_path / "sig" / "metrics.csv"
    p = subprocess.Popen([sys.executable, str(script)])
    deadline = time.time() + 60
    while time.time() < deadline:
        if metrics.exists() and len(metrics.read_text().splitlines()) > 8:
            break
        time.sleep(0.2)
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=60) == 130
    ck = load_checkpoint(tmp_path / "sig" / "checkpoint.pt")["counters"]
    k = ck["episodes"]
    assert k >= 8
    assert [int(r["episode"]) for r in _rows(metrics)] == list(range(1, k + 1))
    # resume to k + 5
    assert subprocess.run([sys.executable, str(script), str(k + 5)], timeout=120).returncode == 0
    assert [int(r["episode"]) for r in _rows(metrics)] == list(range(1, k + 6))
