"""SIGKILL at random moments, resume each time: the run folder ends as if never killed.

``mjdrive-train`` (the real CLI, on the oval, dynamic start) is killed with SIGKILL
``KILLS`` = 12 times in a row and resumed with ``--resume`` after each kill, then run to its
end. Kills land at random moments: a third at a random delay after the start (during imports,
locking, env building, the first episodes), the others a random fraction of a second after a
random number of new episodes (mid-episode, mid-evaluation, mid-checkpoint write). A kill
before the first start wrote its config.json leaves nothing to resume: then the first command
is run again, as a user would. Nothing is asserted about timing; every check is an invariant
of the finished folder.
"""

from __future__ import annotations

import csv
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mjdrive.train.runs.checkpoint import load_checkpoint
from mjdrive.train.runs.lock import RunLock

KILLS = 12
CHECKPOINT_EVERY = 3
NUM_ENVS = 2
EVAL_EVERY = 4
TINY = ["--track", "oval", "--start", "dynamic", "--num-envs", str(NUM_ENVS),
        "--hidden", "16", "16", "--buffer-size", "3000", "--learning-starts", "200",
        "--batch-size", "32", "--exploration-episodes", "5", "--eps-k-max", "60",
        "--train-freq", "2", "--target-update-interval", "50", "--eval-every", str(EVAL_EVERY),
        "--checkpoint-every", str(CHECKPOINT_EVERY), "--checkpoint-every-seconds", "1",
        "--no-progress"]  # fmt: skip


def _max_episode(path: Path) -> int:
    """Largest episode among complete rows of metrics.csv (0 if none)."""
    try:
        text = path.read_text()
    except FileNotFoundError:
        return 0
    best = 0
    for line in text.splitlines(keepends=True)[1:]:
        head = line.split(",", 1)[0]
        if line.endswith("\n") and head.isdigit():
            best = max(best, int(head))
    return best


def _ckpt_episodes(run: Path) -> int:
    ckpt = run / "checkpoint.pt"
    return load_checkpoint(ckpt)["counters"]["episodes"] if ckpt.exists() else 0


def _rows(path: Path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _tb_steps(tb_dir: Path, tag: str) -> list[int]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return [e.step for e in acc.Scalars(tag)]


@pytest.mark.slow
def test_sigkill_at_12_random_moments_then_resume(tmp_path):
    """12 SIGKILLs, 12 resumes: episodes 1..N once each in metrics.csv, every evaluation once in
    eval.csv, TensorBoard's points equal to the CSV rows, the final checkpoint loads and counts
    them; each kill dropped at most checkpoint_every + num_envs - 1 rows (the bound by
    construction: a checkpoint is due once 3 episodes ended since the last, and a step of 2 envs
    can end 2 at once)."""
    seed = random.randrange(2**32)
    rng = random.Random(seed)
    run = tmp_path / "k"
    cli = [sys.executable, "-m", "mjdrive.train.dqn"]
    fresh = [*cli, *TINY, "--name", "k", "--runs-dir", str(tmp_path), "--max-episodes", "100000"]
    resume = [*cli, "--resume", str(run)]
    metrics = run / "metrics.csv"
    dropped = []  # rows past the checkpoint at each kill: the work the resume throws away
    for kill in range(KILLS):
        before = _max_episode(metrics)
        # a kill before the first start wrote config.json leaves nothing to resume: the
        # original command is run again, as a user would
        again = resume if (run / "config.json").exists() else fresh
        p = subprocess.Popen(again, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        if kill % 3 == 0:  # anywhere from the imports to the first episodes
            time.sleep(rng.uniform(0.0, 5.0))
        else:  # after k new episodes, a random fraction of a second later
            k = rng.randint(1, 6)
            deadline = time.monotonic() + 300
            while _max_episode(metrics) < before + k and p.poll() is None:
                assert time.monotonic() < deadline, f"no progress (seed {seed})"
                time.sleep(0.02)
            assert p.poll() is None, f"trainer exited: {p.stderr.read().decode()} (seed {seed})"
            time.sleep(rng.uniform(0.0, 0.5))
        p.send_signal(signal.SIGKILL)
        p.wait()
        p.stderr.close()
        ck = _ckpt_episodes(run)
        assert _max_episode(metrics) >= ck  # no checkpoint ahead of its rows
        dropped.append(_max_episode(metrics) - ck)

    print(f"{KILLS} kills (seed {seed}); rows past the checkpoint at each kill: {dropped}")
    assert max(dropped) <= CHECKPOINT_EVERY + NUM_ENVS - 1, (dropped, seed)
    last = max(_ckpt_episodes(run), 1)
    n = last + 6
    done = subprocess.run(
        [*resume, "--max-episodes", str(n)], capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, (done.stderr, seed)

    rows = _rows(metrics)
    assert [int(r["episode"]) for r in rows] == list(range(1, n + 1)), seed
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps)
    wall = [float(r["wall_time"]) for r in rows]
    assert wall == sorted(wall)
    evals = _rows(run / "eval.csv")
    assert [int(r["episode"]) for r in evals] == list(range(EVAL_EVERY, n + 1, EVAL_EVERY))
    ckpt = load_checkpoint(run / "checkpoint.pt")
    assert ckpt["counters"]["episodes"] == n and ckpt["counters"]["env_steps"] == steps[-1]
    assert "q_net" in load_checkpoint(run / "best.pt")
    assert _tb_steps(run / "tb", "rollout/ep_distance") == steps
    assert _tb_steps(run / "tb", "eval/distance") == [int(r["env_steps"]) for r in evals]
    assert not list(run.glob(".*.tmp"))
    with RunLock(run) as lock:  # nobody holds it now
        assert lock.locked
