"""The actor-learner (--mode async): shared memory, the learner loop, runs, resume, failures."""

import csv
import json
import os
import queue
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from helpers import TINY_TRAIN, make_standin
from mjdrive.train import dqn
from mjdrive.train.actor_learner.affinity import learner_split
from mjdrive.train.actor_learner.learner_worker import LearnerWorker, learner_loop
from mjdrive.train.actor_learner.shared import Control, SharedReplayBuffer, SharedWeights
from mjdrive.train.agent.learner import Learner
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.agent.replay_buffer import ReplayBuffer
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import load_checkpoint
from mjdrive.train.runs.session import LearnerDied

BASE = {**TINY_TRAIN, "mode": "async", "max_update_lag": 20, "weight_sync_every": 4}
RUN_FILES = (
    "config.json",
    "metrics.csv",
    "eval.csv",
    "checkpoint.pt",
    "best.pt",
    "eval_trajectory_best.npz",
    "learner.json",
)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _fill(buf, n, seed=0):
    rng = np.random.default_rng(seed)
    buf.add(
        rng.random((n, 10)),
        rng.integers(0, 7, n),
        rng.random(n),
        rng.random((n, 10)),
        rng.random(n) < 0.1,
    )


# --- shared memory -------------------------------------------------------------------------
def test_shared_replay_samples_like_the_plain_one():
    a, b = ReplayBuffer(100, 10, seed=5), SharedReplayBuffer(100, 10, seed=5)
    for buf in (a, b):
        _fill(buf, 70)
        _fill(buf, 50, seed=1)  # wraps
    assert (a.pos, a.size) == (b.pos, b.size) == (20, 100)
    sa, sb = a.sample(16), b.sample(16)
    for k in sa:
        np.testing.assert_array_equal(sa[k], sb[k])
    c = SharedReplayBuffer(100, 10)
    c.load_state_dict(b.state_dict())
    sb, sc = b.sample(8), c.sample(8)
    for k in sb:
        np.testing.assert_array_equal(sb[k], sc[k])


def test_shared_weights_hand_over_only_complete_versions():
    torch.manual_seed(0)
    src, dst = QNetwork(10, 7, (8,)), QNetwork(10, 7, (8,))
    w = SharedWeights(src)
    w.publish(src)
    have = w.pull(dst, -1)
    assert have == 2 and all(
        torch.equal(a, b) for a, b in zip(src.parameters(), dst.parameters(), strict=True)
    )
    assert w.pull(dst, have) == have  # nothing new
    w.version += 1  # a write under way: keep the old weights
    with torch.no_grad():
        w.flat.zero_()
    assert w.pull(dst, have) == have and not torch.equal(
        dst.net[0].weight, torch.zeros_like(dst.net[0].weight)
    )


def test_shared_weights_stay_shared_through_a_process_pickle():
    # the learner process gets its SharedWeights pickled: its publish must reach the actor's
    import pickle
    from multiprocessing.reduction import ForkingPickler

    import torch.multiprocessing  # noqa: F401  (registers the shared-memory reductions)

    torch.manual_seed(0)
    src, dst = QNetwork(10, 7, (8,)), QNetwork(10, 7, (8,))
    w = SharedWeights(dst)
    other = pickle.loads(ForkingPickler.dumps(w))
    other.publish(src)
    assert w.current == 2 and w.pull(dst, -1) == 2
    assert all(torch.equal(a, b) for a, b in zip(src.parameters(), dst.parameters(), strict=True))


def test_learner_loop_never_runs_ahead_of_the_updates_due():
    cfg = TrainConfig(hidden=(8,), batch_size=8, buffer_size=100, weight_sync_every=3)
    learner = Learner(cfg, 10, 7)
    replay = SharedReplayBuffer(100, 10, seed=0)
    _fill(replay, 50)
    ctl, weights, out = Control(), SharedWeights(learner.q_net), queue.Queue()
    t = threading.Thread(target=learner_loop, args=(cfg, learner, replay, ctl, weights, out))
    t.start()
    try:
        ctl.set("updates_due", 5)
        deadline = time.time() + 30
        while ctl.get("updates_done") < 5 and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        assert ctl.get("updates_done") == learner.updates == 5  # and no more
        assert int(weights.version[0]) > 2 and ctl.get("n_stats") == 5  # caught up: published
        ctl.set("snapshot_req", 1)
        kind, req, data = out.get(timeout=30)
        assert (kind, req) == ("snapshot", 1) and isinstance(data, bytes)
        ctl.set("updates_due", 8)
        while ctl.get("updates_done") < 8 and time.time() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        assert learner.updates == 8
    finally:
        ctl.set("stop", 1)
        t.join(10)
    assert not t.is_alive()


# --- runs ----------------------------------------------------------------------------------
def _check_run(run, episodes, report):
    for name in RUN_FILES:
        assert (run / name).is_file(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tb").iterdir())
    rows = _rows(run / "metrics.csv")
    assert [int(r["episode"]) for r in rows] == list(range(1, episodes + 1))
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps) and steps[-1] == report["env_steps"]
    wall = [float(r["wall_time"]) for r in rows]
    assert wall == sorted(wall)
    assert [int(r["episode"]) for r in _rows(run / "eval.csv")] == list(range(5, episodes + 1, 5))
    ck = load_checkpoint(run / "checkpoint.pt")["counters"]
    assert ck["episodes"] == episodes and ck["env_steps"] == report["env_steps"]
    # the ratio: the learner did exactly the updates due, no more (it caught up at the end)
    assert report["updates"] == report["updates_due"] == ck["updates"] == ck["updates_due"] > 0
    assert report["target_updates_per_env_step"] == 0.5
    assert 0 < report["updates_per_env_step"] <= 0.5


def test_async_thread_run_writes_the_run_folder_and_resumes_continuously(tmp_path):
    cfg = TrainConfig(
        name="a", runs_dir=str(tmp_path), max_episodes=15, async_learner="thread", **BASE
    )
    r1 = dqn.train(cfg, env_fn=make_standin)
    run = tmp_path / "a"
    rep1 = json.loads((run / "learner.json").read_text())
    _check_run(run, 15, rep1)
    assert r1["mode"] == "async" and r1["updates"] == rep1["updates"]
    r2 = dqn.train(
        TrainConfig(**{**cfg.to_dict(), "max_episodes": 25}), resume=True, env_fn=make_standin
    )
    rep2 = json.loads((run / "learner.json").read_text())
    _check_run(run, 25, rep2)
    assert rep2["updates"] > rep1["updates"] and r2["env_steps"] > r1["env_steps"]
    assert int(_rows(run / "metrics.csv")[15]["env_steps"]) > r1["env_steps"]


def test_a_raising_learner_thread_stops_the_run_with_a_checkpoint(tmp_path, monkeypatch):
    real = Learner.update

    def flaky(self, batch, env_steps=None, fine_tune=False):
        if self.updates >= 30:
            raise RuntimeError("boom in the learner")
        return real(self, batch, env_steps, fine_tune)

    monkeypatch.setattr(Learner, "update", flaky)
    cfg = TrainConfig(
        name="x",
        runs_dir=str(tmp_path),
        max_episodes=10**6,
        async_learner="thread",
        **{**BASE, "checkpoint_every": 10**6},
    )
    with pytest.raises(
        LearnerDied,
        match="(?s)learner thread stopped.*boom in the learner.*checkpoint.pt holds.*--resume",
    ):
        dqn.train(cfg, env_fn=make_standin)
    ck = load_checkpoint(tmp_path / "x" / "checkpoint.pt")["counters"]
    rows = _rows(tmp_path / "x" / "metrics.csv")
    assert ck["episodes"] == len(rows) > 0 and ck["env_steps"] >= int(rows[-1]["env_steps"])
    assert ck["updates"] <= 30


def test_async_cuda_without_gpu_is_a_clear_error(capsys):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    assert (
        dqn.main(
            [
                "--mode",
                "async",
                "--device",
                "cuda",
                "--track",
                "oval",
                "--max-episodes",
                "1",
                "--runs-dir",
                "/nonexistent-never-created",
            ]
        )
        == 2
    )
    assert "torch.cuda.is_available() is False" in capsys.readouterr().err


def test_ctrl_c_while_the_learner_starts_exits_130_with_the_resume_command(
    tmp_path, capsys, monkeypatch
):
    """A Ctrl-C before the loop's signal handling (here: while waiting for the learner to
    start) is exit 130 and one line that says how to go on, not a KeyboardInterrupt
    traceback; the command it names then runs the run to its end."""

    def interrupted(self, timeout=600.0):
        raise KeyboardInterrupt

    argv = [
        "--mode", "async", "--async-learner", "thread", "--track", "oval",
        "--name", "k", "--runs-dir", str(tmp_path), "--max-episodes", "1",
        "--num-envs", "2", "--hidden", "16", "16", "--buffer-size", "2000",
    ]  # fmt: skip
    with monkeypatch.context() as m:
        m.setattr(LearnerWorker, "wait_running", interrupted)
        assert dqn.main(argv) == 130
    err = capsys.readouterr().err
    assert "Traceback" not in err and f"mjdrive-train --resume {tmp_path / 'k'}" in err
    with pytest.warns(RuntimeWarning, match="no checkpoint.pt yet"):  # nothing was trained
        assert dqn.main(["--resume", str(tmp_path / "k")]) == 0
    assert "stopped (max_episodes)" in capsys.readouterr().out


# --- cores ---------------------------------------------------------------------------------
def test_the_learner_gets_the_last_core_and_the_actor_the_others():
    assert learner_split(None) is None and learner_split(frozenset({3})) is None
    s = learner_split(frozenset({0, 2, 5}))
    assert (s.actor, s.learner, s.all) == ({0, 2}, {5}, {0, 2, 5})


@pytest.mark.slow  # a learner subprocess per case (~4 s each)
@pytest.mark.skipif(
    not hasattr(os, "sched_setaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs Linux and 2 or more cores",
)
@pytest.mark.parametrize("pin", [True, False])
def test_a_pinned_learner_process_runs_on_its_own_core(tmp_path, monkeypatch, pin):
    before = os.sched_getaffinity(0)
    split = learner_split(frozenset(before))
    seen = {}
    real = LearnerWorker.wait_running

    def record(self, timeout=600.0):  # the learner pins itself before its loop starts
        waited = real(self, timeout)
        seen["learner"] = os.sched_getaffinity(self.pid)
        seen["actor"] = os.sched_getaffinity(0)
        return waited

    monkeypatch.setattr(LearnerWorker, "wait_running", record)
    cfg = TrainConfig(
        name="pin",
        runs_dir=str(tmp_path),
        max_episodes=6,
        **{**BASE, "async_learner": "process", "pin_learner": pin, "tensorboard": False},
    )
    dqn.train(cfg, env_fn=make_standin)
    report = json.loads((tmp_path / "pin" / "learner.json").read_text())
    if pin:
        assert seen == {"learner": split.learner, "actor": split.actor}
        assert report["learner_cores"] == sorted(split.learner)
    else:
        assert seen == {"learner": before, "actor": before}
        assert report["learner_cores"] is None
    assert os.sched_getaffinity(0) == before  # the caller's cores come back


NO_MAIN_GUARD = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from helpers import make_standin
    from mjdrive.train import dqn
    from mjdrive.train.config import TrainConfig

    cfg = TrainConfig(name="g", runs_dir={runs!r}, max_episodes=3, **{base!r})
    dqn.train(cfg, env_fn=make_standin)
""")


@pytest.mark.slow  # a script in a subprocess, spawning a learner (~7 s)
def test_a_script_without_a_main_guard_gets_a_clear_error_not_a_hang(tmp_path):
    # the spawned learner imports this script again and dies at start-up; the trainer once
    # blocked for ever handing it its (larger than a pipe) arguments
    path = tmp_path / "noguard.py"
    path.write_text(
        NO_MAIN_GUARD.format(
            tests=str(Path(__file__).parent),
            runs=str(tmp_path),
            base={**BASE, "hidden": (256, 256)},
        )
    )
    r = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=120)
    assert r.returncode != 0
    assert "LearnerDied" in r.stderr and 'if __name__ == "__main__":' in r.stderr


SCRIPT = textwrap.dedent("""
    import sys
    sys.path.insert(0, {tests!r})
    from helpers import make_standin
    from mjdrive.train import dqn
    from mjdrive.train.config import TrainConfig

    if __name__ == "__main__":  # the learner process is spawned: it imports this file
        cfg = TrainConfig(name="p", runs_dir={runs!r}, max_episodes=int(sys.argv[1]),
                          **{base!r})
        r = dqn.train(cfg, resume=len(sys.argv) > 2, env_fn=make_standin)
        sys.exit(130 if r["interrupted"] else 0)
""")


def _script(tmp_path, **over):
    path = tmp_path / "run.py"
    path.write_text(
        SCRIPT.format(tests=str(Path(__file__).parent), runs=str(tmp_path), base={**BASE, **over})
    )
    return path


def _learner_pid(pid):
    """The spawned learner among the children of ``pid`` (not the resource tracker)."""
    for child in Path(f"/proc/{pid}/task/{pid}/children").read_text().split():
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                return int(child)
        except OSError:
            pass
    return None


def _wait_rows(path, n, p, timeout=240):
    deadline = time.time() + timeout
    while time.time() < deadline and p.poll() is None:
        if path.exists() and len(path.read_text().splitlines()) > n:
            return
        time.sleep(0.2)
    raise AssertionError(f"{path} never got {n} rows")


@pytest.mark.slow
def test_async_process_run_sigint_checkpoint_and_resume(tmp_path):
    script = _script(tmp_path, checkpoint_every=10**6, tensorboard=False)
    metrics = tmp_path / "p" / "metrics.csv"
    p = subprocess.Popen([sys.executable, str(script), "1000000"])
    _wait_rows(metrics, 12, p)
    assert _learner_pid(p.pid) is not None  # the learner is a process of its own
    p.send_signal(signal.SIGINT)
    assert p.wait(timeout=120) == 130
    k = load_checkpoint(tmp_path / "p" / "checkpoint.pt")["counters"]["episodes"]
    assert [int(r["episode"]) for r in _rows(metrics)] == list(range(1, k + 1))
    r = subprocess.run([sys.executable, str(script), str(k + 10), "resume"], timeout=300)
    assert r.returncode == 0
    rows = _rows(metrics)
    assert [int(r["episode"]) for r in rows] == list(range(1, k + 11))
    report = json.loads((tmp_path / "p" / "learner.json").read_text())
    assert report["async_learner"] == "process" and report["updates"] == report["updates_due"]


@pytest.mark.slow
def test_killing_the_learner_process_ends_the_trainer_with_a_checkpoint(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "mjdrive.train.dqn",
        "--mode",
        "async",
        "--track",
        "oval",
        "--num-envs",
        "2",
        "--hidden",
        "32",
        "32",
        "--learning-starts",
        "50",
        "--batch-size",
        "16",
        "--buffer-size",
        "2000",
        "--exploration-episodes",
        "2",
        "--eps-k-max",
        "10",
        "--eval-every",
        "3",
        "--checkpoint-every",
        "1000000",
        "--no-progress",
        "--no-tensorboard",
        "--runs-dir",
        str(tmp_path),
        "--name",
        "k",
        "--max-episodes",
        "1000000",
    ]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    metrics = tmp_path / "k" / "metrics.csv"
    _wait_rows(metrics, 4, p)
    learner = None
    while learner is None and p.poll() is None:  # spawned: wait until it runs updates
        learner = _learner_pid(p.pid)
        time.sleep(0.2)
    time.sleep(2.0)
    os.kill(learner, signal.SIGKILL)
    out, err = p.communicate(timeout=60)  # a hang fails here
    assert p.returncode == 4, err
    assert "learner process" in err and "SIGKILL" in err and "--resume" in err
    ck = load_checkpoint(tmp_path / "k" / "checkpoint.pt")["counters"]
    assert ck["episodes"] == len(_rows(metrics)) > 0


def test_async_policy_ema_evaluates_the_average_and_resumes(tmp_path, monkeypatch):
    from mjdrive.train.policies.training_eval import Evaluator

    submitted = []
    submit = Evaluator.submit

    def spy(self, q_net, at, wall):
        submitted.append({k: v.clone() for k, v in q_net.state_dict().items()})
        return submit(self, q_net, at, wall)

    monkeypatch.setattr(Evaluator, "submit", spy)
    cfg = TrainConfig(
        name="m",
        runs_dir=str(tmp_path),
        max_episodes=15,
        async_learner="thread",
        policy_ema=0.05,
        **BASE,
    )
    dqn.train(cfg, env_fn=make_standin)
    ck = load_checkpoint(tmp_path / "m" / "checkpoint.pt")
    online, avg = ck["q_net"], ck["q_net_policy"]
    assert any(not torch.equal(online[k], avg[k]) for k in avg)
    assert len(submitted) == 3
    # every evaluated network is a whole published average, never the online weights
    best = load_checkpoint(tmp_path / "m" / "best.pt")["q_net"]
    assert any(all(torch.equal(best[k], s[k]) for k in s) for s in submitted)
    dqn.train(
        TrainConfig(**{**cfg.to_dict(), "max_episodes": 20}), resume=True, env_fn=make_standin
    )
    assert load_checkpoint(tmp_path / "m" / "checkpoint.pt")["counters"]["episodes"] == 20
