"""Subprocess runs of ``python -m mjdrive.train.dqn`` and ``.policies.eval_command`` (oval)."""

import csv
import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import missing

import mjdrive.suite  # noqa: F401  (the env the CLIs train and evaluate on)

TINY = [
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
    "3",
    "--no-progress",
]


def _episodes(path):
    with open(path, newline="") as f:
        return [int(r["episode"]) for r in csv.DictReader(f)]


@pytest.mark.slow
def test_cli_run_writes_every_file_of_the_run_folder(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "mjdrive.train.dqn",
        *TINY,
        "--runs-dir",
        str(tmp_path),
        "--name",
        "cli",
        "--max-episodes",
        "6",
        "--seed",
        "1",
        "--video-every",
        "2",
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert out.returncode == 0, out.stderr
    run = tmp_path / "cli"
    for name in (
        "config.json",
        "metrics.csv",
        "eval.csv",
        "checkpoint.pt",
        "best.pt",
        "eval_trajectory_best.npz",
    ):
        assert (run / name).is_file(), name
    assert any(p.name.startswith("events.out.tfevents") for p in (run / "tb").iterdir())
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["track"] == "oval" and cfg["hidden"] == [32, 32] and cfg["max_episodes"] == 6
    with open(run / "metrics.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    from mjdrive.run_folder import EVAL_COLUMNS, METRICS_COLUMNS

    assert reader.fieldnames == METRICS_COLUMNS
    assert [int(r["episode"]) for r in rows] == [1, 2, 3, 4, 5, 6]
    assert all(float(r["epsilon"]) == 1.0 for r in rows[:2])
    with open(run / "eval.csv", newline="") as f:
        reader = csv.DictReader(f)
        evals = list(reader)
    assert reader.fieldnames == EVAL_COLUMNS and [int(r["episode"]) for r in evals] == [3, 6]
    videos = sorted((run / "videos").glob("*.mp4"))  # evals at episodes 3 and 6: one video
    assert [v.name for v in videos] == ["eval_ep0000006.mp4"]
    import imageio.v3 as iio

    assert iio.improps(videos[0]).shape[1:] == (240, 320, 3)
    traj = np.load(run / "eval_trajectory_best.npz")
    assert set(traj.files) == {"x", "y", "arc_length"}
    assert len(traj["x"]) == len(traj["y"]) == len(traj["arc_length"]) > 1
    # the eval CLI loads the best model and prints the three metrics
    trace = tmp_path / "trace" / "eval.csv"
    ev = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjdrive.train.policies.eval_command",
            "--checkpoint",
            str(run / "best.pt"),
            "--episodes",
            "2",
            "--trace",
            str(trace),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert ev.returncode == 0, ev.stderr
    assert "distance" in ev.stdout and "traversal" in ev.stdout and "completion time" in ev.stdout
    # the trace: one row per state, the greedy action is the argmax of the recorded Q-values
    from mjdrive.analysis.trace import read_trace

    t = read_trace(trace)
    assert set(t["episode"]) == {1.0, 2.0}
    acted = ~np.isnan(t["action"])
    q = np.stack([t[c] for c in t if c.startswith("q_")], axis=1)
    assert np.array_equal(np.argmax(q[acted], axis=1), t["action"][acted].astype(int))
    for e in (1.0, 2.0):  # every step acted on but the episode's last (its end state)
        rows = np.flatnonzero(t["episode"] == e)
        assert acted[rows[:-1]].all() and not acted[rows[-1]]
        assert t["step"][rows].tolist() == list(range(len(rows)))
    assert ((t["range_0"][acted] > 0) & (t["range_0"][acted] <= 20.0)).all()


@pytest.mark.slow
def test_cli_sigterm_checkpoints_and_resume_appends(tmp_path):
    cmd = [
        sys.executable,
        "-m",
        "mjdrive.train.dqn",
        *TINY,
        "--runs-dir",
        str(tmp_path),
        "--name",
        "sig",
        "--max-episodes",
        "100000",
        "--checkpoint-every",
        "100000",
        "--no-tensorboard",
    ]
    metrics = tmp_path / "sig" / "metrics.csv"
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and p.poll() is None:
        if metrics.exists() and len(metrics.read_text().splitlines()) > 5:
            break
        time.sleep(0.2)
    p.send_signal(signal.SIGTERM)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, err
    assert "--resume" in out
    k = len(_episodes(metrics))
    assert _episodes(metrics) == list(range(1, k + 1))
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjdrive.train.dqn",
            "--resume",
            str(tmp_path / "sig"),
            "--max-episodes",
            str(k + 3),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert _episodes(metrics) == list(range(1, k + 4))
    saved = json.loads((tmp_path / "sig" / "config.json").read_text())
    assert saved["max_episodes"] == k + 3 and saved["hidden"] == [32, 32]


@pytest.mark.slow
@pytest.mark.gl  # the subprocess renders with the same MUJOCO_GL
def test_eval_cli_scripted_video(tmp_path):
    out = tmp_path / "pp.mp4"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjdrive.train.policies.eval_command",
            "--scripted",
            "--track",
            "oval",
            "--video",
            str(out),
            "--width",
            "64",
            "--height",
            "48",
            "--frame-skip",
            "10",
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    if r.returncode != 0 and "GL" in r.stderr:  # the library loads, but does not render
        missing(f"no offscreen GL here: {r.stderr[-300:]}")
    assert r.returncode == 0, r.stderr
    assert "traversal yes" in r.stdout
    assert out.stat().st_size > 1000


@pytest.mark.slow
def test_eval_cli_trace_of_the_scripted_driver(tmp_path):
    out = tmp_path / "pp.csv"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjdrive.train.policies.eval_command",
            "--scripted",
            "--track",
            "oval",
            "--trace",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert r.returncode == 0, r.stderr
    assert "traversal yes" in r.stdout and "trace:" in r.stdout
    from mjdrive.analysis.trace import TRACE_COLUMNS, read_trace

    t = read_trace(out)
    assert t["goal"][-1] == 1.0 and not t["collision"].any()
    assert np.isnan(t["q_straight"]).all()  # no Q-values for a scripted driver
    assert np.all(np.diff(t["sim_time"]) > 0) and t["arc_length"][-1] > t["arc_length"][0]
    with open(out) as f:
        assert f.readline().strip().split(",") == TRACE_COLUMNS
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "mjdrive.train.policies.eval_command",
            "--scripted",
            "--track",
            "oval",
            "--trace",
            str(out / "x.csv"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "cannot write --trace" in bad.stderr
    other = tmp_path / "other.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(ValueError, match="not an mjdrive-eval --trace file"):
        read_trace(other)


def test_crash_approaches_reads_where_the_wall_first_showed(tmp_path):
    from mjdrive.analysis.trace import TRACE_COLUMNS, crash_approaches, main, read_trace

    # one episode: the wall ahead is out of sight (20 m), shows at 14 m, the car crashes
    fronts = [20.0, 20.0, 14.0, 9.0, 4.0, ""]
    speeds = [10.0, 11.0, 12.0, 10.0, 8.0, 6.0]
    path = tmp_path / "t.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=TRACE_COLUMNS)
        w.writeheader()
        for i, (front, v) in enumerate(zip(fronts, speeds, strict=True)):
            row = dict.fromkeys(TRACE_COLUMNS, 0)
            row.update(
                episode=1,
                step=i,
                speed=v,
                arc_length=100.0 + i,
                range_0=front,
                collision=int(i == 5),
                action="" if i == 5 else 0,
            )
            w.writerow(row)
    (rec,) = crash_approaches(read_trace(path))
    assert rec["sighted_range"] == 14.0 and rec["sighted_speed"] == 12.0
    assert rec["steps_sighted_to_crash"] == 3 and rec["speed_before_crash"] == 8.0
    assert main([str(path), "--track", "oval"]) == 0
    assert main([str(tmp_path / "missing.csv")]) == 2
    assert main([str(path), "--d-max", "0"]) == 2


def test_eval_cli_rejects_a_bad_fps(tmp_path, capsys):
    from mjdrive.train.policies.eval_command import main

    out = tmp_path / "pp.mp4"
    base = ["--scripted", "--track", "oval", "--video", str(out)]
    assert main([*base, "--fps", "25"]) == 2
    assert "valid values are 10, 50" in capsys.readouterr().err
    assert main([*base, "--fps", "50", "--frame-skip", "2"]) == 2
    assert "not both" in capsys.readouterr().err
    assert main(["--scripted", "--track", "oval", "--fps", "50"]) == 2
    assert "add --video" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
@pytest.mark.gl
def test_eval_cli_smooth_video_has_5x_the_frames(tmp_path, capsys):
    import imageio.v3 as iio
    from mjdrive.train.policies.eval_command import main

    counts = {}
    for fps in ("10", "50"):
        out = tmp_path / f"{fps}.mp4"
        argv = [
            "--scripted",
            "--track",
            "oval",
            "--video",
            str(out),
            "--width",
            "64",
            "--height",
            "48",
            "--fps",
            fps,
            "--json",
        ]
        assert main(argv) == 0  # the gl mark checked the backend: a GL error here is a bug
        result = json.loads(capsys.readouterr().out.splitlines()[0])
        assert result["completed"]
        counts[fps] = (result["steps"], sum(1 for _ in iio.imiter(out)))
    (steps10, frames10), (steps50, frames50) = counts["10"], counts["50"]
    assert steps10 == steps50 and frames10 == 1 + steps10
    assert frames50 - 1 == 5 * (frames10 - 1)
