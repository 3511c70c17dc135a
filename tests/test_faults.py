"""Faults a run must survive: wall-time checkpoints, a locked run folder, a failed write, a
start that dies before its first checkpoint, and TensorBoard kept in step with the CSVs.

The kill-at-random-moments test is tests/test_faults_kill.py (slow).
"""

from __future__ import annotations

import csv
import errno
import functools
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import torch
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig, build_parser
from mjdrive.train.runs import session
from mjdrive.train.runs.checkpoint import (
    CheckpointError,
    CheckpointSchedule,
    load_checkpoint,
    prepare_run_folder,
)
from mjdrive.train.runs.lock import LOCK_FILE, RunLock, RunLockedError

from mjdrive.run_folder import CsvWriter, atomic_write_bytes, remove_stale_temp_files, truncate_csv

TINY = dict(
    num_envs=2,
    hidden=(16, 16),
    buffer_size=2000,
    learning_starts=50,
    batch_size=16,
    exploration_episodes=3,
    eps_k_max=30,
    train_freq=2,
    target_update_interval=20,
    eval_every=4,
    checkpoint_every=3,
    checkpoint_every_seconds=0.0,
    progress=False,
    tensorboard=False,
    seed=1,
)


def _episodes(path: Path) -> list[int]:
    with open(path, newline="") as f:
        return [int(r["episode"]) for r in csv.DictReader(f)]


# --- the schedule ---------------------------------------------------------------------------
def test_schedule_by_episodes_or_seconds_whichever_first():
    t = [100.0]
    s = CheckpointSchedule(5, 2.0, clock=lambda: t[0])
    assert not s.due(4)
    assert s.due(5) and s.due(7)  # several envs can end episodes in one step: >=, not ==
    t[0] = 101.9
    assert not s.due(1)
    t[0] = 102.0
    assert s.due(1)  # 2 s passed with only one episode done
    s.saved(1)
    assert not s.due(5) and s.due(6)
    t[0] = 104.0
    assert s.due(2)


def test_schedule_seconds_zero_is_by_episodes_only_and_resumes_from_a_count():
    s = CheckpointSchedule(10, 0.0, episodes=40, now=0.0, clock=lambda: 1e9)
    assert not s.due(49) and s.due(50)
    with pytest.raises(ValueError, match="every_episodes"):
        CheckpointSchedule(0, 1.0)
    with pytest.raises(ValueError, match="every_seconds"):
        CheckpointSchedule(1, float("nan"))


def test_config_field_checkpoint_every_seconds():
    assert TrainConfig().checkpoint_every_seconds == 120.0
    with pytest.raises(ValueError, match="checkpoint_every_seconds"):
        TrainConfig(checkpoint_every_seconds=-1).validate()
    assert "--checkpoint-every-seconds" in build_parser().format_help()


def test_wall_time_checkpoints_come_without_episode_checkpoints(tmp_path, monkeypatch):
    """With checkpoint_every out of reach, checkpoints still come by the clock: a fake one that
    ticks one second per reading (one reading per env step), so the test does not depend on
    the machine's speed."""
    ticks = iter(range(10**9))
    monkeypatch.setattr(
        session,
        "CheckpointSchedule",
        functools.partial(CheckpointSchedule, clock=lambda: float(next(ticks))),
    )
    saved = []
    real = session.save_checkpoint

    def spy(path, payload):
        if Path(path).name == "checkpoint.pt":
            saved.append((payload["counters"]["env_steps"], payload["counters"]["episodes"]))
        real(path, payload)

    monkeypatch.setattr(session, "save_checkpoint", spy)
    cfg = TrainConfig(
        name="w",
        runs_dir=str(tmp_path),
        max_episodes=8,
        **{**TINY, "checkpoint_every": 10**6, "checkpoint_every_seconds": 10.0},
    )
    dqn.train(cfg, env_fn=make_standin)
    periodic = saved[:-1]  # the last one is the final checkpoint
    # one tick per lockstep of 2 envs: a checkpoint every 10 ticks = 20 env steps
    assert len(periodic) >= 2 and [s for s, _ in periodic] == [
        20 * (k + 1) for k in range(len(periodic))
    ], saved
    assert saved[-1][1] == 8


# --- prepare_run_folder: a start that died before its first checkpoint -----------------------
def test_resume_without_a_checkpoint_starts_over(tmp_path):
    run = tmp_path / "r"
    run.mkdir()
    (run / "config.json").write_text("{}")
    w = CsvWriter(run / "metrics.csv", ["episode", "x"])
    w.write({"episode": 1, "x": 0.5})
    w.close()
    with pytest.warns(RuntimeWarning, match="starting it over"):
        assert prepare_run_folder(run, resume=True) is False
    assert _episodes(run / "metrics.csv") == []  # the aborted start's rows are dropped
    with pytest.raises(CheckpointError, match="cannot resume"):
        prepare_run_folder(tmp_path / "nothing", resume=True)
    (run / "checkpoint.pt").write_bytes(b"x")
    assert prepare_run_folder(run, resume=True) is True
    with pytest.raises(ValueError, match="already holds a run"):
        prepare_run_folder(run, resume=False)


def test_cli_resume_of_a_start_killed_before_its_first_checkpoint(tmp_path, capsys):
    """config.json and rows exist, checkpoint.pt does not: --resume restarts at episode 1."""
    cfg = TrainConfig(name="early", runs_dir=str(tmp_path), max_episodes=4, **TINY)
    dqn.train(cfg, env_fn=make_standin)
    run = tmp_path / "early"
    os.remove(run / "checkpoint.pt")
    with pytest.warns(RuntimeWarning, match="starting it over"):
        r = dqn.train(cfg, resume=True, env_fn=make_standin)
    assert r["episodes"] == 4 and _episodes(run / "metrics.csv") == [1, 2, 3, 4]


def test_truncate_csv_drops_a_row_cut_short_by_a_crash(tmp_path):
    path = tmp_path / "m.csv"
    path.write_text("episode,a,b\n1,2,3\n2,2,3\n3,2,3\n1")  # "1" = the start of row 15
    assert truncate_csv(path, 2) == 2
    assert path.read_text().splitlines() == ["episode,a,b", "1,2,3", "2,2,3"]


# --- the lock -------------------------------------------------------------------------------
HOLD = textwrap.dedent("""
    import sys, time
    from mjdrive.train.runs.lock import RunLock
    lock = RunLock(sys.argv[1]).acquire()
    print("locked", flush=True)
    time.sleep(600)
""")


def _holder(run: Path) -> subprocess.Popen:
    p = subprocess.Popen([sys.executable, "-c", HOLD, str(run)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "locked"
    return p


def test_lock_refuses_a_second_holder_in_this_process(tmp_path):
    with RunLock(tmp_path / "r"):
        with pytest.raises(RunLockedError, match=f"pid {os.getpid()}"):
            RunLock(tmp_path / "r").acquire()
    with RunLock(tmp_path / "r") as again:  # released on exit
        assert again.locked


def test_second_trainer_refused_and_a_killed_holders_lock_is_stale(tmp_path, capsys):
    run = tmp_path / "busy"
    p = _holder(run)
    try:
        cfg = TrainConfig(name="busy", runs_dir=str(tmp_path), max_episodes=2, **TINY)
        with pytest.raises(RunLockedError, match=f"in use by another trainer \\(pid {p.pid} "):
            dqn.train(cfg, env_fn=make_standin)
        assert not (run / "metrics.csv").exists()  # refused before writing anything
        code = dqn.main(
            [
                "--name",
                "busy",
                "--runs-dir",
                str(tmp_path),
                "--track",
                "oval",
                "--max-episodes",
                "1",
            ]
        )
        err = capsys.readouterr().err
        assert code == 2 and f"pid {p.pid}" in err and "--name" in err
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    assert f"pid {p.pid}" in (run / LOCK_FILE).read_text()  # the dead holder's note remains
    r = dqn.train(cfg, env_fn=make_standin)  # ... but does not block
    assert r["episodes"] == 2


# --- failed writes --------------------------------------------------------------------------
def test_atomic_write_failure_names_the_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    path = tmp_path / "f.bin"
    atomic_write_bytes(path, b"old")

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="No space left") as info:
        atomic_write_bytes(path, b"new")
    assert info.value.filename == str(path) and info.value.errno == errno.ENOSPC
    assert path.read_bytes() == b"old" and sorted(os.listdir(tmp_path)) == ["f.bin"]


def test_disk_full_at_a_checkpoint_stops_the_run_and_keeps_the_last_one(tmp_path, monkeypatch):
    """fsync of the 3rd checkpoint.pt fails with ENOSPC: train() raises an OSError naming
    checkpoint.pt, the 2nd checkpoint is intact (it loads and holds what was saved then), no
    temp file is left, and a resume continues the CSVs with no gap or duplicate."""
    run = tmp_path / "full"
    real_fsync, calls = os.fsync, []
    real_save, saved = session.save_checkpoint, []

    def save(path, payload):  # what each checkpoint held, as the trainer handed it over
        net = {k: v.detach().clone() for k, v in payload["q_net"].items()}
        saved.append((dict(payload["counters"]), net))
        real_save(path, payload)

    def fsync(fd):
        if ".checkpoint.pt." in os.readlink(f"/proc/self/fd/{fd}"):
            calls.append(fd)
            if len(calls) == 3:
                raise OSError(errno.ENOSPC, "No space left on device")
        real_fsync(fd)

    monkeypatch.setattr(os, "fsync", fsync)
    monkeypatch.setattr(session, "save_checkpoint", save)
    cfg = TrainConfig(name="full", runs_dir=str(tmp_path), max_episodes=40, **TINY)
    with pytest.raises(OSError, match="No space left") as info:
        dqn.train(cfg, env_fn=make_standin)
    assert info.value.filename == str(run / "checkpoint.pt")
    assert len(saved) == len(calls) == 3  # the 3rd failed, and no later write was tried
    on_disk = load_checkpoint(run / "checkpoint.pt")
    (counters, net), (third, _) = saved[1], saved[2]
    assert on_disk["counters"] == counters  # the 2nd checkpoint, whole (wall_time included)
    assert on_disk["q_net"].keys() == net.keys()
    assert all(torch.equal(on_disk["q_net"][k], v) for k, v in net.items())
    kept = counters["episodes"]  # checkpoint_every=3: the 2nd at episode 6 (7 if two end at 5)
    assert 6 <= kept < third["episodes"] < 40 and not list(run.glob(".*.tmp"))
    with RunLock(run) as lock:  # the lock was released on the way out
        assert lock.locked
    monkeypatch.setattr(os, "fsync", real_fsync)
    r = dqn.train(
        TrainConfig(**{**cfg.to_dict(), "max_episodes": kept + 5}), resume=True, env_fn=make_standin
    )
    assert r["episodes"] == kept + 5
    assert _episodes(run / "metrics.csv") == list(range(1, kept + 6))


def test_stale_temp_files_removed(tmp_path):
    (tmp_path / ".checkpoint.pt.abc123.tmp").write_bytes(b"half")
    (tmp_path / "checkpoint.pt").write_bytes(b"whole")
    assert [p.name for p in remove_stale_temp_files(tmp_path)] == [".checkpoint.pt.abc123.tmp"]
    assert os.listdir(tmp_path) == ["checkpoint.pt"]


FILL = textwrap.dedent("""
    import resource, sys
    limit = int(sys.argv[1])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))  # files stop growing: EFBIG
    from mjdrive.train.dqn import main
    sys.exit(main(sys.argv[2:]))
""")


@pytest.mark.slow
def test_cli_file_size_limit_exit_3_names_the_checkpoint(tmp_path):
    """A real write failure in ``mjdrive-train`` (RLIMIT_FSIZE: a file may not grow past 100 kB,
    as on a full disk): with --save-buffer checkpoint.pt grows past it. Exit code 3, the
    message names checkpoint.pt, the previous checkpoint loads."""
    args = [
        "--track",
        "oval",
        "--name",
        "f",
        "--runs-dir",
        str(tmp_path),
        "--num-envs",
        "1",
        "--hidden",
        "16",
        "16",
        "--buffer-size",
        "5000",
        "--learning-starts",
        "100",
        "--batch-size",
        "16",
        "--exploration-episodes",
        "5",
        "--eps-k-max",
        "50",
        "--eval-every",
        "0",
        "--checkpoint-every",
        "2",
        "--save-buffer",
        "--no-tensorboard",
        "--no-progress",
        "--max-episodes",
        "100000",
    ]
    r = subprocess.run(
        [sys.executable, "-c", FILL, str(100_000), *args],
        capture_output=True,
        text=True,
        timeout=300,
    )
    ckpt = tmp_path / "f" / "checkpoint.pt"
    assert r.returncode == 3, r.stderr
    assert f"could not write {ckpt}" in r.stderr and "--resume" in r.stderr, r.stderr
    assert load_checkpoint(ckpt)["counters"]["episodes"] >= 2
    assert not list(ckpt.parent.glob(".*.tmp"))


# --- TensorBoard in step with the CSVs -------------------------------------------------------
def _tb_steps(tb_dir: Path, tag: str) -> list[int]:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(tb_dir), size_guidance={"scalars": 0})
    acc.Reload()
    return [e.step for e in acc.Scalars(tag)]


def _env_steps(path: Path) -> list[int]:
    with open(path, newline="") as f:
        return [int(r["env_steps"]) for r in csv.DictReader(f)]


def test_tensorboard_drops_events_past_the_checkpoint(tmp_path):
    """Events logged after the checkpoint (a hard kill's leftovers) are purged on resume, none
    at or before it: TensorBoard's episode points are exactly the CSV's rows."""
    from torch.utils.tensorboard import SummaryWriter

    base = {**TINY, "tensorboard": True, "num_envs": 3}
    cfg = TrainConfig(name="tb", runs_dir=str(tmp_path), max_episodes=10, **base)
    r1 = dqn.train(cfg, env_fn=make_standin)
    run = tmp_path / "tb"
    leftover = SummaryWriter(str(run / "tb"))  # what a killed process had flushed
    for k in range(1, 4):
        leftover.add_scalar("rollout/ep_distance", 1.0, r1["env_steps"] + k)
    leftover.close()
    dqn.train(
        TrainConfig(**{**cfg.to_dict(), "max_episodes": 20}), resume=True, env_fn=make_standin
    )
    assert _tb_steps(run / "tb", "rollout/ep_distance") == _env_steps(run / "metrics.csv")
    assert _episodes(run / "metrics.csv") == list(range(1, 21))
