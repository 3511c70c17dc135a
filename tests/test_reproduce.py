"""mjdrive-reproduce: per-run numbers from fabricated run folders, the report, job planning,
the trainer's errors for bad overrides, a smoke run."""

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import require_module
from helpers import PLATEAU, TINY_QUICK, TRAVERSE, make_run, write_csv
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import save_checkpoint
from mjdrive.train.study import cli, launch, options, protocol_aggregates, report_tables, summary
from mjdrive.train.study import generalization_step as gen

import mjdrive
from mjdrive.run_folder import METRICS_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
REPS = ["--bootstrap-reps", "50"]  # few resamples: the report's layout, not its intervals


@pytest.fixture()
def out(tmp_path):
    runs = tmp_path / "runs"
    make_run(runs, "fixed-s0", "fixed", 0, PLATEAU)
    make_run(runs, "dynamic-s0", "dynamic", 0, TRAVERSE)
    make_run(runs, "dynamic-s1", "dynamic", 1, PLATEAU)
    return tmp_path


def test_stall_episode_definition():
    ep = np.array([10, 20, 30, 40, 50])
    assert summary.stall_episode(ep, np.array([1.0, 50, 96, 90, 100])) == 30  # 96 >= 95
    assert summary.stall_episode(ep, np.array([1.0, 50, 94, 90, 100])) == 50
    assert summary.stall_episode(ep, np.zeros(5)) == 10  # never moved: the first eval
    assert summary.stall_episode(np.zeros(0), np.zeros(0)) is None


def test_plateau_run(out):
    r = summary.summarize_run(out / "runs" / "fixed-s0")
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
    r = summary.summarize_run(out / "runs" / "dynamic-s0")
    assert r["first_traversal_episode"] == 60
    assert r["first_traversal_env_steps"] == 600
    assert r["first_traversal_wall_time_s"] == pytest.approx(60.5)
    assert r["lap_time_first_min"] == pytest.approx(2.0)
    assert r["lap_time_best_min"] == pytest.approx(1.5)
    assert r["lap_time_best_episode"] == 90
    assert r["lap_time_reduction_pct"] == pytest.approx(25.0)
    assert r["traversals"] == 4
    assert r["eval_completion_after_first_traversal"] == pytest.approx(0.75)  # 3 of the 4 after
    assert r["max_distance"] == 174 and r["max_distance_episode"] == 60
    assert r["stall_episode"] == 50  # 170 >= 0.95 * 174


def test_the_final_policy_lap_is_the_best_by_rules_not_the_fastest(out):
    # without best.pt the rule is replayed on eval.csv: with best-by fixed, the fastest lap
    r = summary.summarize_run(out / "runs" / "dynamic-s0")
    assert r["lap_time_final_min"] == r["lap_time_best_min"] == pytest.approx(1.5)
    assert r["final_policy_episode"] == 90
    # with best-by starts, the evaluation that completed most starts, whatever its lap
    run = out / "runs" / "dynamic-s0"
    cfg = json.loads((run / "config.json").read_text())
    cfg.update(best_by="starts", eval_starts=2)
    (run / "config.json").write_text(json.dumps(cfg))
    e = summary.read_columns(run / "eval.csv")
    completed = np.nan_to_num(e["completed"]) > 0.5
    slow = int(np.argmax(np.where(completed, e["completion_time_min"], -np.inf)))
    lines = (run / "eval.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = [dict(zip(header, line.split(","), strict=True)) for line in lines[1:]]
    for i, row in enumerate(rows):
        row["starts_distance"] = "10"
        row["starts_completed"] = "2" if i == slow else "1"
    header += [] if "starts_completed" in header else ["starts_distance", "starts_completed"]
    body = [",".join(row.get(h, "") for h in header) for row in rows]
    (run / "eval.csv").write_text("\n".join([",".join(header), *body]) + "\n")
    r = summary.summarize_run(run)
    assert r["lap_time_final_min"] == pytest.approx(float(e["completion_time_min"][slow]))
    assert r["lap_time_final_min"] > r["lap_time_best_min"]


def test_headline_counts_a_seed_without_a_traversal_as_later_than_any():
    def run(name, wall, lap=None, held=None):
        return {
            "run": name,
            "protocol": "dynamic",
            "first_traversal_episode": None if wall is None else 10,
            "first_traversal_env_steps": None if wall is None else 100,
            "first_traversal_wall_time_s": wall,
            "eval_completion_after_first_traversal": held,
            "lap_time_first_min": lap,
            "lap_time_best_min": None if lap is None else lap - 2,
            "lap_time_final_min": None if lap is None else lap - 1,
            "episodes": 25 if name == "a" else 15,
        }

    runs = [run("a", 300.0, 20.0, 0.5), run("b", 100.0, 24.0, 1.0), run("c", None)]
    gen = [{"run": "a", "cell": "train_jittered_fixed", "completion_rate": 0.9}]
    h = protocol_aggregates.headline(runs, gen)["dynamic"]
    assert h["seeds"] == 3 and h["traversed"] == 2
    assert h["first_traversal_wall_s_median"] == 300.0  # of 100, 300 and "never"
    assert h["lap_first_min_median"] == 22.0 and h["lap_final_min_median"] == 21.0
    assert h["eval_completion_after_first_traversal"] == 0.75
    assert h["completion_rate_jittered_fixed"] == 0.9
    assert h["completion_rate_unseen_starts"] is None
    # laps 19/20 and 23/24 of the first; 15 and 5 episodes after a traversal at episode 10
    assert h["lap_final_over_first_median"] == pytest.approx((19 / 20 + 23 / 24) / 2)
    assert h["fine_tune_episode_share_median"] == pytest.approx(1.0)
    runs.append(run("d", None))
    assert protocol_aggregates.headline(runs)["dynamic"]["first_traversal_wall_s_median"] is None


def test_aggregate_only_writes_reports(out, capsys):
    assert (
        cli.main(
            [
                "--out",
                str(out),
                "--aggregate-only",
                "--no-generalization",
                "--tracks",
                "oval",
                "--publish",
                str(out / "published"),
                *REPS,
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    (traversed,) = [r for r in s["runs"] if r["first_traversal_episode"] is not None]
    # the headline: medians over the seeds, of the traversed ones for the traversal numbers
    assert s["dynamic"] == {
        "seeds": 2,
        "traversed": 1,
        # 1 of 2 seeds traversed: the median lies among the seeds that never did
        "first_traversal_wall_s_median": None,
        "first_traversal_env_steps_median": None,
        "first_traversal_episode_median": None,
        "eval_completion_after_first_traversal": pytest.approx(0.75),
        "completion_rate_jittered_fixed": None,  # no generalisation in this report
        "completion_rate_unseen_starts": None,
        "lap_first_min_median": pytest.approx(2.0),
        "lap_final_min_median": pytest.approx(1.5),
        "lap_final_over_first_median": pytest.approx(0.75),
        "fine_tune_episode_share_median": pytest.approx((traversed["episodes"] - 60) / 60),
    }
    assert s["fixed"]["seeds"] == 1 and s["fixed"]["traversed"] == 0
    assert s["fixed"]["max_distance_m_median"] == 100 and s["fixed"]["stall_episode_median"] == 50
    pub = out / "published"
    assert json.loads((pub / "summary.json").read_text()) == s
    assert (pub / "RESULTS.md").is_file() and not (pub / "runs").exists()
    dyn = s["aggregate"]["dynamic"]
    assert dyn["n_runs"] == 2 and dyn["traversed"] == 1
    assert dyn["first_traversal_episode"]["n"] == 1
    assert dyn["first_traversal_episode"]["median"] == 60
    assert dyn["lap_time_reduction_pct"]["median"] == pytest.approx(25.0)
    assert dyn["max_distance"]["median"] == pytest.approx(137.0)
    assert s["aggregate"]["fixed"]["stall_episode"]["median"] == 50
    assert s["compute"] == {
        "runs": 3,
        "env_steps": 3000,
        "episodes": 300,
        "wall_time_s": pytest.approx(301.5),
    }
    assert [r["run"] for r in s["runs"]] == ["fixed-s0", "dynamic-s0", "dynamic-s1"]
    assert s["machine"]["cpu_count"] == os.cpu_count()
    # rliable over the max greedy distances: dynamic 174 and 100 m, fixed 100 m
    st = s["statistics"]
    assert st["iqm"]["dynamic"]["iqm"] == pytest.approx(137.0)  # two runs: their mean
    assert st["improvement"]["p"] == pytest.approx(0.75)  # 174 > 100, and a tie (1/2)
    fixed_profile = st["profile"]["fixed"]
    assert fixed_profile["tau"][0] == 0 and fixed_profile["tau"][-1] == pytest.approx(
        s["track_length_m"]
    )
    assert [
        f for t, f in zip(fixed_profile["tau"], fixed_profile["fraction"], strict=True) if t < 100
    ] == [1.0] * sum(t < 100 for t in fixed_profile["tau"])
    # the curve ends at the shortest run that did not complete: 1000 env steps
    curve = st["curve"]
    assert curve["env_steps"][-1] == pytest.approx(1000.0)
    assert curve["dynamic"]["iqm"][-1] == pytest.approx(137.0)  # best so far: 174 and 100
    assert curve["fixed"]["iqm"][-1] == pytest.approx(100.0)
    md = (out / "RESULTS.md").read_text()
    for text in (
        "≈ 960 m",
        "53 000-54 000",
        "11.0 min -> 6.2 min",
        "1 of 2 seeds",
        "2.00 min -> 1.50 min, the final policy (the fastest evaluation: 1.50 min)",
        "| dynamic-s0 | dynamic | 0 |",
        "mjdrive-reproduce --out",
        "figs/distance.png",
        "Compute",
        "## Where the runs fail",
        "- (a bin never entered)",
        "## Statistics over seeds (rliable)",
        "P(dynamic > fixed), max greedy distance: **0.75**",
        "![performance profile](figs/performance_profile.png)",
        "![sample efficiency](figs/sample_efficiency.png)",
    ):
        assert text in md, text
    assert "$" not in md  # every template field was filled
    for fig in ("distance.png", "performance_profile.png", "sample_efficiency.png"):
        assert (out / "figs" / fig).is_file(), fig
    assert not (out / "generalization.csv").exists()
    assert "not all trained with the same settings" not in md


def test_a_folder_of_runs_with_different_settings_says_which(out):
    """Runs gathered from two studies: the report names the settings that differ, per run;
    a config.json from before --loss existed counts as the Huber run it was."""
    cfg_path = out / "runs" / "dynamic-s1" / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg.update(loss="mse", max_wall_time=3600.0)
    cfg_path.write_text(json.dumps(cfg))
    assert (
        cli.main(
            [
                "--out",
                str(out),
                "--aggregate-only",
                "--no-generalization",
                "--tracks",
                "oval",
                *REPS,
            ]
        )
        == 0
    )
    s = json.loads((out / "summary.json").read_text())
    assert summary.differing_settings(s["runs"]) == ["loss", "max_wall_time"]
    assert s["runs"][0]["train_settings"]["loss"] == "huber"  # no "loss" key
    assert s["runs"][0]["train_settings"]["n_step"] == 1  # nor "n_step": 1-step
    md = (out / "RESULTS.md").read_text()
    assert "not all trained with the same settings" in md
    assert "| run | loss | max_wall_time |" in md
    assert "| fixed-s0 | huber | 0 |" in md and "| dynamic-s1 | mse | 3600 |" in md
    # the study line describes the runs found, not the command's preset
    assert "protocols fixed, dynamic, seeds 2 (0-1)" in md
    assert "`n_step=1`" in md and "`fine_tune_episodes=-1`" in md  # shared by all three
    assert s["shared_settings"]["fixed_start_fraction"] == 0.0  # the paper's dynamic start


def test_shared_settings_name_the_dynamic_starts_fixed_fraction():
    def run(protocol, fraction):
        kwargs = {} if fraction is None else {"fixed_start_fraction": fraction}
        return {"protocol": protocol, "train_settings": {"task_kwargs": kwargs, "lr": 1e-4}}

    both = [run("fixed", 0.5), run("dynamic", 0.1), run("dynamic", 0.1)]
    assert summary.shared_settings(both)["fixed_start_fraction"] == 0.1  # the dynamic runs'
    assert summary.shared_settings([run("dynamic", None)])["fixed_start_fraction"] == 0.0
    mixed = summary.shared_settings([run("dynamic", 0.1), run("dynamic", 0.0)])
    assert "fixed_start_fraction" not in mixed and mixed["lr"] == 1e-4


def test_failure_map_of_a_run(tmp_path):
    d = make_run(tmp_path / "runs", "dynamic-s0", "dynamic_start", 0, PLATEAU)
    rows = list(csv.DictReader(open(d / "metrics.csv", encoding="utf-8")))
    for i, row in enumerate(rows):  # starts all around the 174 m oval, 60 m each
        row.update(start_arc_length=(7 * i) % 174, distance=60.0)
        if i % 4 == 0:  # every 4th crashes
            row.update(collision=1, r_col=-100)
    write_csv(d / "metrics.csv", METRICS_COLUMNS, rows)
    f = summary.summarize_run(d)["failures"]
    assert f["episodes"] == 100 and f["from_episode"] == 1
    assert sum(v["failures"] for v in f["features"].values()) == 25
    assert 0.0 < f["traversal_probability"] < 1.0
    assert f["worst_bin_hazard"] > 0 and f["worst_bin_m"][1] > f["worst_bin_m"][0]
    # A run folder from before start_arc_length was logged has no map (and no error).
    old = make_run(tmp_path / "old", "fixed-s0", "fixed_start", 0, PLATEAU)
    cols = [c for c in METRICS_COLUMNS if c != "start_arc_length"]
    write_csv(old / "metrics.csv", cols, [dict.fromkeys(cols, 0)])
    assert summary.summarize_run(old)["failures"] is None


def test_aggregate_only_without_runs(tmp_path):
    assert cli.main(["--out", str(tmp_path), "--aggregate-only", "--no-generalization"]) == 2


def _run_file(job) -> dict:
    return json.loads(job.config_file.read_text())


def test_plan_jobs_fresh_resume_skip(tmp_path):
    args, study = options.resolve(
        [
            "--out",
            str(tmp_path),
            "--seeds",
            "3",
            "--protocols",
            "dynamic",
            "--max-wall-time",
            "120",
            "--num-envs",
            "2",
        ]
    )
    runs = tmp_path / "runs"
    (runs / "dynamic-s1").mkdir(parents=True)
    (runs / "dynamic-s1" / "checkpoint.pt").write_bytes(b"x")
    (runs / "dynamic-s2").mkdir()
    (runs / "dynamic-s2" / "DONE").write_text("{}")
    jobs = launch.plan_jobs(study, tmp_path)
    assert [j.name for j in jobs] == ["dynamic-s0", "dynamic-s1", "dynamic-s2"]
    fresh, resumed, done = jobs
    # every run starts from its config file: the paper preset, the options on top
    cfg = _run_file(fresh)
    assert TrainConfig.from_dict(cfg).validate().to_dict() == cfg
    want = {
        "name": "dynamic-s0",
        "runs_dir": str(runs),
        "track": "paper",
        "start": "dynamic",
        "seed": 0,
        "max_wall_time": 120.0,
        "num_envs": 2,
        "max_episodes": 0,
        "fine_tune_episodes": 5000,
        "progress": False,
        "torch_threads": 1,
        "n_step": 3,
        "lr": 3e-4,
        "loss": "mse",
        "lr_decay_start": 650_000,
    }
    assert {k: cfg[k] for k in want} == want
    assert launch.attempt_argv(fresh) == ["--config", str(fresh.config_file)]
    assert launch.attempt_argv(resumed) == [
        "--config",
        str(resumed.config_file),
        "--resume",
        str(runs / "dynamic-s1"),
    ]
    assert resumed.resumed and done.skipped
    # a resume gets what its run has left of the budget (120 s), not the whole budget again
    save_checkpoint(
        runs / "dynamic-s1" / "checkpoint.pt", {"q_net": {}, "counters": {"wall_time": 100.25}}
    )
    assert launch.attempt_argv(resumed)[2:4] == ["--max-wall-time", "19.750"]
    save_checkpoint(
        runs / "dynamic-s1" / "checkpoint.pt", {"q_net": {}, "counters": {"wall_time": 130.0}}
    )
    assert launch.attempt_argv(resumed)[2:4] == ["--max-wall-time", "0.001"]
    # runs that may share a machine leave their cores to the scheduler
    assert cfg["pin_learner"] is True
    shared = launch.plan_jobs(study, tmp_path, shared_machine=True)
    assert _run_file(shared[0])["pin_learner"] is False
    launch.plan_jobs(study, tmp_path)  # the files as the rest of the test expects them
    # a folder without checkpoint.pt is moved aside before a fresh start
    (runs / "dynamic-s0").mkdir()
    assert launch.attempt_argv(fresh)[-1] == str(fresh.config_file)
    assert not (runs / "dynamic-s0").exists()
    assert [p.name.split(".stale-")[0] for p in runs.glob("*.stale-*")] == ["dynamic-s0"]


def test_a_trainer_option_reaches_every_run_and_a_bad_value_gets_the_trainers_error(
    tmp_path, capsys
):
    _, study = options.resolve(["--out", str(tmp_path), "--seeds", "1", "--loss", "huber"])
    assert {_run_file(j)["loss"] for j in launch.plan_jobs(study, tmp_path)} == {"huber"}
    with pytest.raises(SystemExit) as exc:
        options.resolve(["--loss", "l1"])
    with pytest.raises(ValueError) as trainer:
        TrainConfig(loss="l1").validate()
    assert exc.value.code == 2 and str(trainer.value) in capsys.readouterr().err


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--n-step", "0"),
        ("--lr", "0"),
        ("--target-update-interval", "0"),
        ("--lr-decay-steps", "-1"),
        ("--lr-final", "1"),
        ("--eps-k-max", "10"),
    ],
)
def test_a_bad_trainer_value_gets_the_trainers_own_error(flag, value, capsys):
    with pytest.raises(SystemExit) as exc:
        options.resolve([flag, value])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert dqn_error([flag, value], capsys) in err


def dqn_error(argv, capsys) -> str:
    """What mjdrive-train prints for the same options."""
    from mjdrive.train import dqn

    assert dqn.main(argv) == 2
    return capsys.readouterr().err.removeprefix("mjdrive-train: error: ").strip()


@pytest.mark.parametrize(
    "argv, text",
    [
        (["--n-steps", "3"], "--n-steps (did you mean --n-step"),
        (["--budget-minutes", "20"], "--max-wall-time SECONDS"),
        (["--quick"], "--preset quick"),
        (["--seed", "3"], "--seeds N and --first-seed F"),
        (["--extra-args", "--num-envs 2"], "mjdrive-train options themselves"),
        (["--preset", "fast"], "invalid choice: 'fast'"),
        (["--seeds", "0"], "'seeds'=0 must be an integer >= 1"),
        (["--tracks", "nowhere.csv"], "nowhere.csv"),
    ],
)
def test_a_wrong_option_name_is_named_with_the_fix(argv, text, capsys):
    with pytest.raises(SystemExit) as exc:
        options.resolve(argv)
    assert exc.value.code == 2 and text in capsys.readouterr().err


def test_first_seed_shifts_the_seed_range(tmp_path):
    _, study = options.resolve(
        [
            "--out",
            str(tmp_path),
            "--seeds",
            "2",
            "--first-seed",
            "3",
            "--protocols",
            "fixed",
            "dynamic",
        ]
    )
    jobs = launch.plan_jobs(study, tmp_path)
    assert [j.name for j in jobs] == ["fixed-s3", "fixed-s4", "dynamic-s3", "dynamic-s4"]
    assert all(_run_file(j)["seed"] == j.seed for j in jobs)
    assert (
        report_tables.seeds_text(3, 2) == "2 (3-4)"
        and report_tables.seeds_text(3, 1) == "1 (seed 3)"
    )


def test_several_tracks_get_a_folder_each(tmp_path):
    _, study = options.resolve(
        [
            "--out",
            str(tmp_path),
            "--preset",
            "quick",
            "--tracks",
            "oval",
            "technical",
            "--seeds",
            "1",
        ]
    )
    jobs = launch.plan_jobs(study, tmp_path)
    assert [(j.track, j.run_dir.relative_to(tmp_path).as_posix()) for j in jobs] == [
        ("oval", "oval/runs/fixed-s0"),
        ("oval", "oval/runs/dynamic-s0"),
        ("technical", "technical/runs/fixed-s0"),
        ("technical", "technical/runs/dynamic-s0"),
    ]
    assert _run_file(jobs[2])["track"] == "technical"


def test_generalization_helpers():
    assert gen.held_out_tracks("paper") == ["paper_mirror", "spiral", "technical"]
    assert "oval" not in gen.held_out_tracks("oval")
    rows = [
        {
            "protocol": "dynamic",
            "cell": "train_fixed",
            "completion_rate": c,
            "mean_distance_fraction": f,
        }
        for c, f in ((1.0, 1.0), (0.0, 0.2), (1.0, 0.9))
    ]
    m = gen.generalization_matrix(rows)
    assert m["dynamic"]["train_fixed"] == {"n": 3, "completion_rate": 1.0, "distance_fraction": 0.9}


def _reproduce(args, cwd, timeout):
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p),
    }
    return subprocess.run(
        [sys.executable, "-m", "mjdrive.train.study", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=str(cwd),
    )


@pytest.mark.slow
def test_quick_smoke_run(tmp_path):
    out = tmp_path / "res"
    proc = _reproduce([*TINY_QUICK, "--out", str(out), "--jobs", "2"], tmp_path, 300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("fixed-s0", "dynamic-s0"):
        run = out / "runs" / name
        for f in (
            "config.json",
            "metrics.csv",
            "eval.csv",
            "checkpoint.pt",
            "provenance.json",
            "DONE",
        ):
            assert (run / f).is_file(), f"{name}/{f}"
        assert (out / "runs" / f"{name}.log").is_file()
        assert json.loads((run / "config.json").read_text()) == json.loads(
            (out / "runs" / f"{name}.json").read_text()
        )  # trained from its config file
    for f in (
        "summary.json",
        "RESULTS.md",
        "reproduce.json",
        "generalization.csv",
        "figs/distance.png",
        "figs/epsilon.png",
        "figs/completion_time.png",
        "figs/performance_profile.png",
        "figs/sample_efficiency.png",
    ):
        assert (out / f).is_file(), f
    s = json.loads((out / "summary.json").read_text())
    assert {r["run"] for r in s["runs"]} == {"fixed-s0", "dynamic-s0"}
    # the invocation records the code it ran (the version; the commit when from a checkout)
    (inv,) = s["train_commands"]
    assert inv["code"]["mjdrive"] == mjdrive.__version__
    assert all(j["returncode"] == 0 for j in s["jobs"])
    # a second invocation skips the finished runs
    again = _reproduce([*TINY_QUICK, "--out", str(out), "--jobs", "2"], tmp_path, 300)
    assert again.returncode == 0, again.stdout + again.stderr
    assert again.stdout.count("already finished") == 2


@pytest.mark.slow
def test_trainer_bootstrap_ignores_a_shadowing_checkout(tmp_path):
    """A job started from a checkout root must not import the checkout's bare mjdrive/."""
    (tmp_path / "mjdrive").mkdir()
    (tmp_path / "mjdrive" / "__init__.py").write_text("raise ImportError('shadow copy')\n")
    probe = launch.TRAINER_BOOTSTRAP.replace("sys.exit(main())", "print(main.__module__)")
    r = subprocess.run(
        [sys.executable, "-c", probe],
        cwd=tmp_path,
        env=launch.child_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "mjdrive.train.dqn"
    shadowed = subprocess.run(
        [sys.executable, "-c", "import mjdrive"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "shadow copy" in shadowed.stderr  # what the bootstrap protects against


def test_the_ray_backend_without_ray_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert cli.main(["--preset", "quick", "--out", str(tmp_path), "--backend", "ray"]) == 2
    assert 'pip install "mjdrive[ray]"' in capsys.readouterr().err


def test_an_address_where_nothing_answers_is_named(tmp_path, capsys):
    require_module("ray", "ray")
    import socket

    with socket.socket() as s:  # a port that was free a moment ago
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    assert (
        cli.main(
            [
                "--preset",
                "quick",
                "--out",
                str(tmp_path),
                "--backend",
                "ray",
                "--address",
                f"127.0.0.1:{port}",
            ]
        )
        == 2
    )
    err = capsys.readouterr().err
    assert f"--address 127.0.0.1:{port}: nothing answers" in err and "ray start --head" in err


@pytest.mark.slow
def test_a_study_over_two_tracks_reports_each_and_all(tmp_path):
    for track in ("oval", "technical"):
        make_run(tmp_path / track / "runs", "fixed-s0", "fixed", 0, PLATEAU)
        d = make_run(tmp_path / track / "runs", "dynamic-s0", "dynamic", 0, TRAVERSE)
        for run in (d, d.with_name("fixed-s0")):
            cfg = json.loads((run / "config.json").read_text())
            (run / "config.json").write_text(json.dumps({**cfg, "track": track}))
    assert cli.main(["--out", str(tmp_path), "--aggregate-only", "--no-generalization", *REPS]) == 0
    lengths = {}
    for track in ("oval", "technical"):
        s = json.loads((tmp_path / track / "summary.json").read_text())
        assert s["settings"]["tracks"] == [track] and (tmp_path / track / "RESULTS.md").is_file()
        lengths[track] = s["track_length_m"]
    index = json.loads((tmp_path / "summary.json").read_text())
    # max greedy distance over each track's length: fixed 100 m, dynamic 174 m on both
    assert index["iqm"]["fixed"]["iqm"] == pytest.approx(
        np.mean([100 / lengths["oval"], 100 / lengths["technical"]])
    )
    assert index["iqm"]["dynamic"]["n"] == 1
    assert index["improvement"]["p"] == pytest.approx(1.0)
    md = (tmp_path / "RESULTS.md").read_text()
    assert "[oval/RESULTS.md](oval/RESULTS.md)" in md and "**1.00**" in md


def test_aggregate_only_takes_the_folders_recorded_study(out):
    """The study of the last training invocation: quick caps, also from before 0.2.0."""
    (out / "reproduce.json").write_text(
        json.dumps(
            {
                "invocations": [
                    {
                        "time": "t",
                        "command": "mjdrive-reproduce --quick",
                        "settings": {"quick": True, "generalization_seconds": 12.0},
                    }
                ]
            }
        )
    )
    args, study = options.resolve(["--out", str(out), "--aggregate-only"])
    assert (study.preset, study.generalization_starts, study.generalization_seconds) == (
        "quick",
        2,
        12.0,
    )
    _, explicit = options.resolve(["--out", str(out), "--aggregate-only", "--preset", "paper"])
    assert explicit.preset == "paper"
