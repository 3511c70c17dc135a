"""mjdrive-reproduce: per-run numbers from fabricated run folders, job planning, a smoke run."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import PLATEAU, TRAVERSE, make_run, write_csv
from mjdrive.train import reproduce as rp

from mjdrive.run_folder import METRICS_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def out(tmp_path):
    runs = tmp_path / "runs"
    make_run(runs, "fixed-s0", "fixed", 0, PLATEAU)
    make_run(runs, "dynamic-s0", "dynamic", 0, TRAVERSE)
    make_run(runs, "dynamic-s1", "dynamic", 1, PLATEAU)
    return tmp_path


def test_stall_episode_definition():
    ep = np.array([10, 20, 30, 40, 50])
    assert rp.stall_episode(ep, np.array([1.0, 50, 96, 90, 100])) == 30  # 96 >= 0.95 * 100
    assert rp.stall_episode(ep, np.array([1.0, 50, 94, 90, 100])) == 50
    assert rp.stall_episode(ep, np.zeros(5)) == 10  # never moved: the first eval
    assert rp.stall_episode(np.zeros(0), np.zeros(0)) is None


def test_plateau_run(out):
    r = rp.summarize_run(out / "runs" / "fixed-s0")
    assert r["protocol"] == "fixed" and r["seed"] == 0
    assert r["max_distance"] == 100 and r["max_distance_episode"] == 80
    assert r["max_distance_env_steps"] == 800
    assert r["stall_episode"] == 50  # first eval >= 95 m
    assert r["stall_fraction_of_run"] == pytest.approx(0.5)
    assert r["first_traversal_episode"] is None and r["traversals"] == 0
    assert r["lap_time_reduction_pct"] is None
    assert r["episodes"] == 100 and r["env_steps"] == 1000
    assert r["wall_time_s"] == pytest.approx(100.5)  # the last eval ran after the last episode
    assert r["early_episodes"] == 20 and r["early_mean_distance"] == pytest.approx(2.0)
    fr = r["distance_at_fraction"]
    assert fr["0.1"] == 5 and fr["0.5"] == 96 and fr["0.725"] == 99 and fr["1"] == 90


def test_traversal_run(out):
    r = rp.summarize_run(out / "runs" / "dynamic-s0")
    assert r["first_traversal_episode"] == 60
    assert r["first_traversal_env_steps"] == 600
    assert r["first_traversal_wall_time_s"] == pytest.approx(60.5)
    assert r["lap_time_first_min"] == pytest.approx(2.0)
    assert r["lap_time_best_min"] == pytest.approx(1.5)
    assert r["lap_time_best_episode"] == 90
    assert r["lap_time_reduction_pct"] == pytest.approx(25.0)
    assert r["traversals"] == 4
    assert r["max_distance"] == 174 and r["max_distance_episode"] == 60
    assert r["stall_episode"] == 50  # 170 >= 0.95 * 174


def test_aggregate_only_writes_reports(out, capsys):
    assert rp.main(["--out", str(out), "--aggregate-only", "--no-generalization",
                    "--track", "oval"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    dyn = summary["aggregate"]["dynamic"]
    assert dyn["n_runs"] == 2 and dyn["traversed"] == 1
    assert dyn["first_traversal_episode"]["n"] == 1
    assert dyn["first_traversal_episode"]["median"] == 60
    assert dyn["lap_time_reduction_pct"]["median"] == pytest.approx(25.0)
    assert dyn["max_distance"]["median"] == pytest.approx(137.0)
    assert summary["aggregate"]["fixed"]["stall_episode"]["median"] == 50
    assert summary["compute"] == {"runs": 3, "env_steps": 3000, "episodes": 300,
                                  "wall_time_s": pytest.approx(301.5)}
    assert [r["run"] for r in summary["runs"]] == ["fixed-s0", "dynamic-s0", "dynamic-s1"]
    assert summary["machine"]["cpu_count"] == os.cpu_count()
    md = (out / "RESULTS.md").read_text()
    for text in ("≈ 960 m", "53 000-54 000", "11.0 min -> 6.2 min", "1 of 2 seeds",
                 "2.00 min -> 1.50 min (-25 %)", "| dynamic-s0 | dynamic | 0 |",
                 "mjdrive-reproduce --out", "figs/distance.png", "Compute",
                 "## Where the runs fail", "- (a bin never entered)"):
        assert text in md, text
    assert (out / "figs" / "distance.png").is_file()
    assert not (out / "generalization.csv").exists()
    assert "not all trained with the same settings" not in md


def test_a_folder_of_runs_with_different_settings_says_which(out):
    """Runs gathered from two studies: the report names the settings that differ, per run;
    a config.json from before --loss existed counts as the Huber run it was."""
    cfg_path = out / "runs" / "dynamic-s1" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg.update(loss="mse", max_wall_time=3600.0)
    cfg_path.write_text(json.dumps(cfg))
    assert rp.main(["--out", str(out), "--aggregate-only", "--no-generalization",
                    "--track", "oval"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert rp.differing_settings(summary["runs"]) == ["loss", "max_wall_time"]
    assert summary["runs"][0]["train_settings"]["loss"] == "huber"  # no "loss" key
    md = (out / "RESULTS.md").read_text()
    assert "not all trained with the same settings" in md
    assert "| run | loss | max_wall_time |" in md
    assert "| fixed-s0 | huber | 0 |" in md and "| dynamic-s1 | mse | 3600 |" in md
    # the settings line describes the runs found, not the command's defaults
    assert "protocols fixed, dynamic, seeds 2, budget (varies: see the table below) min" in md
    assert "TD loss (varies: see the table below)" in md
    assert "fine-tune -1 episodes" in md  # shared by all three (TrainConfig's default)


def test_extra_args_may_be_a_single_option(tmp_path):
    # argparse alone rejects "--extra-args --save-buffer" (the value looks like an option).
    args = rp.resolve_args(["--out", str(tmp_path), "--extra-args", "--save-buffer"])
    assert args.extra == ["--save-buffer"]
    jobs = rp.plan_jobs(args, tmp_path)
    assert jobs[0].cmd[-1] == "--save-buffer"


def test_failure_map_of_a_run(tmp_path):
    d = make_run(tmp_path / "runs", "dynamic-s0", "dynamic_start", 0, PLATEAU)
    rows = list(csv.DictReader(open(d / "metrics.csv", encoding="utf-8")))
    for i, row in enumerate(rows):  # starts all around the 174 m oval, 60 m each
        row.update(start_arc_length=(7 * i) % 174, distance=60.0)
        if i % 4 == 0:  # every 4th crashes
            row.update(collision=1, r_col=-100)
    write_csv(d / "metrics.csv", METRICS_COLUMNS, rows)
    f = rp.summarize_run(d)["failures"]
    assert f["episodes"] == 100 and f["from_episode"] == 1
    assert sum(v["failures"] for v in f["features"].values()) == 25
    assert 0.0 < f["traversal_probability"] < 1.0
    assert f["worst_bin_hazard"] > 0 and f["worst_bin_m"][1] > f["worst_bin_m"][0]
    summary = {"runs": [rp.summarize_run(d)]}
    assert summary["runs"][0]["failures"] == f
    # A run folder from before start_arc_length was logged has no map (and no error).
    old = make_run(tmp_path / "old", "fixed-s0", "fixed_start", 0, PLATEAU)
    cols = [c for c in METRICS_COLUMNS if c != "start_arc_length"]
    write_csv(old / "metrics.csv", cols, [dict.fromkeys(cols, 0)])
    assert rp.summarize_run(old)["failures"] is None


def test_aggregate_only_without_runs(tmp_path):
    assert rp.main(["--out", str(tmp_path), "--aggregate-only", "--no-generalization"]) == 2


def test_plan_jobs_fresh_resume_skip(tmp_path):
    args = rp.resolve_args(["--out", str(tmp_path), "--seeds", "3", "--protocols", "dynamic",
                            "--budget-minutes", "2", "--extra-args", "--num-envs 2"])
    runs = tmp_path / "runs"
    (runs / "dynamic-s1").mkdir(parents=True)
    (runs / "dynamic-s1" / "checkpoint.pt").write_bytes(b"x")
    (runs / "dynamic-s2").mkdir()
    (runs / "dynamic-s2" / "DONE").write_text("{}")
    jobs = rp.plan_jobs(args, tmp_path)
    assert [j.name for j in jobs] == ["dynamic-s0", "dynamic-s1", "dynamic-s2"]
    fresh, resumed, done = jobs
    assert fresh.cmd[1:3] == ["-c", rp._TRAINER_BOOTSTRAP]
    c = fresh.cmd
    assert c[c.index("--n-step") + 1] == "3" and c[c.index("--lr") + 1] == "0.0003"
    assert c[c.index("--lr-decay-start") + 1] == "650000"
    assert c[c.index("--lr-decay-steps") + 1] == "650000"
    assert c[c.index("--lr-final") + 1] == "3e-05"
    assert c[c.index("--loss") + 1] == "mse"
    assert c[c.index("--name") + 1] == "dynamic-s0"
    assert c[c.index("--runs-dir") + 1] == str(runs)
    assert c[c.index("--max-wall-time") + 1] == "120"
    assert c[c.index("--max-episodes") + 1] == "0"
    assert c[c.index("--eps-k-max") + 1] == "3000"
    assert c[c.index("--track") + 1] == "paper"
    assert "--no-progress" in c and c[c.index("--torch-threads") + 1] == "1"
    assert c[-2:] == ["--num-envs", "2"]  # extra args last: they override
    assert resumed.resumed and "--resume" in resumed.cmd and "--name" not in resumed.cmd
    assert resumed.cmd[resumed.cmd.index("--resume") + 1] == str(runs / "dynamic-s1")
    assert "--max-wall-time" in resumed.cmd
    assert done.skipped and not done.cmd


def test_loss_reaches_the_trainer_and_a_bad_one_is_named(tmp_path, capsys):
    args = rp.resolve_args(["--out", str(tmp_path), "--seeds", "1", "--loss", "mse"])
    c = rp.plan_jobs(args, tmp_path)[0].cmd
    assert c[c.index("--loss") + 1] == "mse"
    with pytest.raises(SystemExit) as exc:
        rp.resolve_args(["--loss", "l1"])
    assert exc.value.code == 2 and "--loss" in capsys.readouterr().err


def test_first_seed_shifts_the_seed_range(tmp_path):
    args = rp.resolve_args(["--out", str(tmp_path), "--seeds", "2", "--first-seed", "3",
                            "--protocols", "fixed", "dynamic"])
    jobs = rp.plan_jobs(args, tmp_path)
    assert [j.name for j in jobs] == ["fixed-s3", "fixed-s4", "dynamic-s3", "dynamic-s4"]
    assert all(j.cmd[j.cmd.index("--seed") + 1] == str(j.seed) for j in jobs)
    assert rp._seed_range(rp._settings(args)) == "3-4"
    assert rp._seed_range({"seeds": 5}) == "5"  # a summary written before --first-seed
    assert rp._seed_range({"seeds": 1, "first_seed": 3}) == "3 only"


def test_quick_defaults_and_overrides():
    a = rp.resolve_args(["--quick"])
    assert (a.track, a.seeds, a.budget_minutes, a.k_max, a.exploration_episodes,
            a.eval_every, a.fine_tune_episodes) == ("oval", 2, 1.0, 300, 20, 10, 50)
    b = rp.resolve_args(["--quick", "--seeds", "1", "--budget-minutes", "0.2"])
    assert (b.seeds, b.budget_minutes, b.track) == (1, 0.2, "oval")
    c = rp.resolve_args([])
    assert (c.track, c.seeds, c.budget_minutes, c.k_max, c.jobs) == (
        "paper", 3, 20.0, 3000, os.cpu_count())


def test_generalization_helpers():
    assert rp.held_out_tracks("paper") == ["paper_mirror", "spiral", "technical"]
    assert "oval" not in rp.held_out_tracks("oval")
    rows = [{"protocol": "dynamic", "cell": "train_fixed", "completion_rate": c,
             "mean_distance_fraction": f} for c, f in ((1.0, 1.0), (0.0, 0.2), (1.0, 0.9))]
    m = rp.generalization_matrix(rows)
    assert m["dynamic"]["train_fixed"] == {"n": 3, "completion_rate": 1.0,
                                           "distance_fraction": 0.9}


@pytest.mark.slow
def test_quick_smoke_run(tmp_path):
    out = tmp_path / "res"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
    proc = subprocess.run(
        [sys.executable, "-m", "mjdrive.train.reproduce", "--quick", "--out", str(out),
         "--seeds", "1", "--budget-minutes", "0.1", "--no-generalization", "--jobs", "2"],
        capture_output=True, text=True, timeout=120, env=env, cwd=str(tmp_path))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("fixed-s0", "dynamic-s0"):
        run = out / "runs" / name
        for f in ("config.json", "metrics.csv", "eval.csv", "checkpoint.pt", "DONE"):
            assert (run / f).is_file(), f"{name}/{f}"
        assert (out / "runs" / f"{name}.log").is_file()
    for f in ("summary.json", "RESULTS.md", "reproduce.json", "figs/distance.png",
              "figs/epsilon.png", "figs/completion_time.png"):
        assert (out / f).is_file(), f
    summary = json.loads((out / "summary.json").read_text())
    assert {r["run"] for r in summary["runs"]} == {"fixed-s0", "dynamic-s0"}
    assert all(j["returncode"] == 0 for j in summary["jobs"])
    # a second invocation skips the finished runs
    again = subprocess.run(
        [sys.executable, "-m", "mjdrive.train.reproduce", "--quick", "--out", str(out),
         "--seeds", "1", "--budget-minutes", "0.1", "--no-generalization", "--jobs", "2"],
        capture_output=True, text=True, timeout=60, env=env, cwd=str(tmp_path))
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("already finished") == 2


@pytest.mark.slow
def test_trainer_bootstrap_ignores_a_shadowing_checkout(tmp_path):
    """A job started from a checkout root must not import the checkout's bare mjdrive/."""
    (tmp_path / "mjdrive").mkdir()
    (tmp_path / "mjdrive" / "__init__.py").write_text("raise ImportError('shadow copy')\n")
    probe = rp._TRAINER_BOOTSTRAP.replace("sys.exit(main())", "print(main.__module__)")
    r = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=rp._child_env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "mjdrive.train.dqn"
    shadowed = subprocess.run([sys.executable, "-c", "import mjdrive"], cwd=tmp_path,
                              capture_output=True, text=True, timeout=120)
    assert "shadow copy" in shadowed.stderr  # what the bootstrap protects against


@pytest.mark.parametrize("flag, value", [("--n-step", "0"), ("--lr", "0"),
                                         ("--target-update-interval", "0"),
                                         ("--lr-decay-steps", "-1"), ("--lr-final", "1"),
                                         ("--first-seed", "-1")])
def test_bad_learner_options_are_named(flag, value, capsys):
    with pytest.raises(SystemExit) as exc:
        rp.resolve_args([flag, value])
    assert exc.value.code == 2
    assert f"{flag} must be" in capsys.readouterr().err
