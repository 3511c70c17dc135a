"""``mjdrive-reproduce --backend ray`` on a local cluster (``ray.init(num_cpus=2)``): the same
report files as the local backend, and a run whose worker is killed resumes from its
checkpoint."""

import csv
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import require_module
from helpers import TINY_QUICK

require_module("ray", "ray")  # in the dev extra: skips without it here, fails under CI=true
ROOT = Path(__file__).resolve().parents[1]


def _start(args, cwd):
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
        "RAY_AUTH_MODE": "disabled",
    }
    return subprocess.Popen(
        [sys.executable, "-m", "mjdrive.train.study", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=str(cwd),
    )


def _files(out: Path) -> set[str]:
    """Every file under ``out``, TensorBoard event files by their folder only."""
    return {
        re.sub(r"tb/events\.out\.tfevents\..*", "tb/<events>", p.relative_to(out).as_posix())
        for p in out.rglob("*")
        if p.is_file()
    }


def _headings(md: str) -> list[str]:
    return [line for line in md.splitlines() if line.startswith("#")]


@pytest.mark.slow
def test_the_ray_backend_writes_the_same_report_files_as_the_local_one(tmp_path):
    outs = {}
    for backend in ("local", "ray"):
        out = tmp_path / backend
        p = _start([*TINY_QUICK, "--out", str(out), "--jobs", "2", "--backend", backend], tmp_path)
        log, _ = p.communicate(timeout=400)
        assert p.returncode == 0, log
        outs[backend] = out
    local, ray = outs["local"], outs["ray"]
    assert _files(local) == _files(ray)
    for f in (
        "RESULTS.md",
        "summary.json",
        "generalization.csv",
        "figs/performance_profile.png",
        "figs/sample_efficiency.png",
        "runs/fixed-s0/DONE",
        "runs/dynamic-s0/best.pt",
    ):
        assert (ray / f).is_file(), f
    assert _headings((local / "RESULTS.md").read_text()) == _headings(
        (ray / "RESULTS.md").read_text()
    )
    s_local, s_ray = (json.loads((o / "summary.json").read_text()) for o in (local, ray))
    assert set(s_local) == set(s_ray)
    assert s_ray["settings"]["backend"] == "ray"
    assert [j["returncode"] for j in s_ray["jobs"]] == [0, 0]
    assert "(ray, " in (ray / "runs" / "fixed-s0.log").read_text()


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


@pytest.mark.slow
def test_a_killed_ray_worker_is_retried_and_its_run_resumes_from_the_checkpoint(tmp_path):
    out = tmp_path / "out"
    run = out / "runs" / "dynamic-s0"
    log = out / "runs" / "dynamic-s0.log"
    p = _start(
        [
            "--preset",
            "quick",
            "--seeds",
            "1",
            "--protocols",
            "dynamic",
            "--out",
            str(out),
            "--jobs",
            "2",
            "--backend",
            "ray",
            "--no-generalization",
            "--bootstrap-reps",
            "50",
            "--max-wall-time",
            "0",
            "--max-env-steps",
            "5000",
            "--learning-starts",
            "300",
            "--buffer-size",
            "20000",
            "--batch-size",
            "32",
            "--hidden",
            "32",
            "32",
            "--checkpoint-every",
            "4",
            "--eval-every",
            "4",
        ],
        tmp_path,
    )
    pid = killed_at = None
    deadline = time.time() + 300
    while time.time() < deadline and p.poll() is None:
        text = log.read_text() if log.is_file() else ""
        found = re.findall(r"start \(ray, [^,]+, pid (\d+)\)", text)
        metrics = run / "metrics.csv"
        if found and (run / "checkpoint.pt").is_file() and metrics.is_file():
            rows = _rows(metrics)
            if len(rows) >= 10:
                pid, killed_at = int(found[0]), len(rows)
                os.kill(pid, signal.SIGKILL)
                break
        time.sleep(0.2)
    assert pid is not None, "the run never got to its first checkpoint"
    output, _ = p.communicate(timeout=400)
    assert p.returncode == 0, output
    text = log.read_text()
    resumed = re.findall(
        r"resume \(ray, [^,]+, pid (\d+)\): mjdrive-train --config \S+ "
        r"--resume \S+",
        text,
    )
    assert len(resumed) == 1 and int(resumed[0]) != pid, text  # a new worker resumed it
    rows = _rows(run / "metrics.csv")
    episodes = [int(r["episode"]) for r in rows]
    assert episodes == list(range(1, len(rows) + 1))  # no duplicate, no gap
    assert len(rows) > killed_at // 2
    steps = [int(r["env_steps"]) for r in rows]
    assert steps == sorted(steps)  # counted on from the checkpoint (lockstep envs may tie)
    (stop,) = re.findall(r"stopped \(max_env_steps\) after (\d+) episodes, (\d+) env steps", text)
    assert int(stop[0]) == len(rows) and int(stop[1]) >= 5000  # the budget counted on
    evals = [int(r["episode"]) for r in _rows(run / "eval.csv")]
    assert evals == sorted(set(evals))
    assert (run / "DONE").is_file()
    s = json.loads((out / "summary.json").read_text())
    assert s["jobs"][0]["returncode"] == 0 and s["jobs"][0]["resumed"] is True
