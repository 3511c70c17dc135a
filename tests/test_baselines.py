"""benchmarks/baselines.py (issue #36, items 2 and 3): every agent kind trains a row,
checkpoints, resumes from the step count it saved and scores; the table command aggregates
score JSONs; bad arguments get clear errors.

The smoke rows run each agent's real machinery (the SB3 class, the checkpoint, the resume,
``mjdrive.benchmark.score``) with *tiny* hyperparameters in place of the zoo's (small nets,
small buffers, short PPO rollouts) on the oval, for a few thousand env steps, so that they
take seconds; the rows of docs/BASELINES.md use the zoo's settings. The table tests write
score JSONs by hand (fabricated inputs of the table writer: they test the aggregation and the
page, not any agent), in the format ``mjdrive.benchmark.score`` writes.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal

import pytest
from conftest import require_module

from benchmarks import baseline_runs, baseline_sb3, baselines, baselines_table
from benchmarks.baseline_agents import AGENTS, sb3_kwargs
from benchmarks.baseline_runs import EXIT_INTERRUPTED, Row, row_status, run_row

#: Tiny stand-ins for the zoo's settings, per agent (same algorithm, same id).
TINY = {
    "sb3-dqn": {"n_envs": 1, "hp": {"learning_starts": 100, "buffer_size": 2000,
                                   "batch_size": 32, "train_freq": 4, "gradient_steps": 1,
                                   "target_update_interval": 100, "exploration_fraction": 0.5,
                                   "policy_kwargs": {"net_arch": [32, 32]}}},
    "sb3-ppo": {"n_envs": 2, "hp": {"n_steps": 128, "batch_size": 64, "n_epochs": 2,
                                   "policy_kwargs": {"net_arch": [32, 32]}}},
    "sb3-sac": {"n_envs": 1, "hp": {"learning_starts": 100, "buffer_size": 2000,
                                   "batch_size": 32, "learning_rate": "lin_7.3e-4",
                                   "policy_kwargs": {"net_arch": [32, 32]}}},
    "sb3-ppo-continuous": {"n_envs": 2, "hp": {"n_steps": 128, "batch_size": 64,
                                              "n_epochs": 2,
                                              "policy_kwargs": {"net_arch": [32, 32]}}},
}  # fmt: skip
BUDGET = {"mjdrive-dqn": 6000}  # past the trainer's learning_starts (5000): it learns


def _tiny(name: str):
    agent = AGENTS[name]
    if name not in TINY:
        return agent
    return dataclasses.replace(agent, n_envs=TINY[name]["n_envs"], hyperparameters=TINY[name]["hp"])


def _interrupt_once_past(monkeypatch, steps: int) -> dict:
    """SIGINT this process once the training cars have made ``steps`` env steps, as Ctrl-C
    would: the row stops at its next step, writes a checkpoint and returns 130. (Both the SB3
    rows and mjdrive-train train on a ``TrackVectorEnv``; scoring and evaluation do not.)"""
    from mjdrive.vector import TrackVectorEnv

    seen = {"steps": 0, "at": None}
    step = TrackVectorEnv.step

    def counting(self, actions):
        result = step(self, actions)
        seen["steps"] += self.num_envs
        if seen["at"] is None and seen["steps"] >= steps:
            seen["at"] = seen["steps"]
            os.kill(os.getpid(), signal.SIGINT)
        return result

    monkeypatch.setattr(TrackVectorEnv, "step", counting)
    return seen


def _checkpoint_steps(folder, sb3: bool) -> int:
    if sb3:
        import zipfile

        with zipfile.ZipFile(folder / baseline_sb3.CHECKPOINT) as z:
            return json.loads(z.read("state.json"))["env_steps"]
    from mjdrive.train.runs.checkpoint import load_checkpoint

    return int(load_checkpoint(folder / "checkpoint.pt")["counters"]["env_steps"])


@pytest.mark.slow  # trains a few thousand env steps per agent
@pytest.mark.parametrize("name", list(AGENTS))
def test_row_trains_checkpoints_resumes_and_scores(name, tmp_path, monkeypatch):
    require_module("stable_baselines3", "bench")
    agent = _tiny(name)
    steps = BUDGET.get(name, 1500)
    row = Row(agent, "oval", seed=0, steps=steps, score_episodes=1)
    folder = row.folder(tmp_path)
    seen = _interrupt_once_past(monkeypatch, steps // 2)

    assert run_row(row, tmp_path, checkpoint_seconds=1.0) == EXIT_INTERRUPTED
    saved = _checkpoint_steps(folder, agent.is_sb3)
    assert seen["at"] is not None and steps // 2 <= seen["at"] <= saved < steps
    assert row_status(row, tmp_path) == "started" and not (folder / "score.json").exists()

    assert run_row(row, tmp_path, checkpoint_seconds=1.0) == 0
    train = json.loads((folder / "train.json").read_text())
    assert train["last_session"]["from_env_steps"] == saved  # continued, not from 0
    assert train["env_steps"] >= steps and train["wall_time_s"] > 0
    assert train["command"] == row.command()
    score = json.loads((folder / "score.json").read_text())
    assert score["track"] == "oval" and score["episodes"] == 1 and len(score["drives"]) == 2
    assert 0.0 <= score["score"] <= 1.0
    ids = score["env_ids"]["unseen_starts"]
    assert ("Continuous" in ids) == agent.continuous
    if agent.is_sb3:
        from stable_baselines3.common.save_util import load_from_zip_file

        assert len(train["sessions"]) == 2
        data, _, _ = load_from_zip_file(folder / baseline_sb3.FINAL, load_data=True)
        # SB3's schedules (epsilon, SAC's learning rate) ran over the whole budget, not anew
        assert data["_total_timesteps"] == steps and data["num_timesteps"] == train["env_steps"]
        lines = (folder / baseline_sb3.EPISODES).read_text().splitlines()[1:]
        episodes = [int(x.split(",")[0]) for x in lines]
        env_steps = [int(x.split(",")[1]) for x in lines]
        assert episodes == list(range(1, len(episodes) + 1))  # none twice after the resume
        assert env_steps == sorted(env_steps)
        assert train["episodes"] == len(episodes)
    else:
        assert (folder / "score-best.json").is_file() and (folder / "best.pt").is_file()
    assert row_status(row, tmp_path) == "scored"
    before = (folder / "score.json").stat().st_mtime_ns
    assert run_row(row, tmp_path) == 0  # a scored row is skipped
    assert (folder / "score.json").stat().st_mtime_ns == before


SMALL = ["--tracks", "oval", "--seeds", "0", "--steps", "200", "--score-episodes", "1"]


@pytest.mark.slow  # two rows as processes, then the same command again
def test_all_runs_the_rows_and_skips_them_once_scored(tmp_path, capsys):
    require_module("stable_baselines3", "bench")
    argv = ["all", "--agents", "sb3-dqn", "mjdrive-dqn", *SMALL, "--out", str(tmp_path)]
    assert baselines.main([*argv, "--jobs", "2"]) == 0
    for name in ("sb3-dqn-s0", "mjdrive-dqn-s0"):
        folder = tmp_path / "oval" / name
        assert json.loads((folder / "score.json").read_text())["episodes"] == 1
        assert "score" in (folder / "log.txt").read_text()
    capsys.readouterr()
    assert baselines.main(argv) == 0
    assert "2 rows, 2 already scored" in capsys.readouterr().out


@pytest.mark.slow  # starts a local Ray cluster
def test_all_on_ray(tmp_path):
    require_module("stable_baselines3", "bench")
    require_module("ray", "ray")
    argv = ["all", "--agents", "sb3-dqn", *SMALL, "--out", str(tmp_path), "--backend", "ray"]
    assert baselines.main(argv) == 0
    score = json.loads((tmp_path / "oval" / "sb3-dqn-s0" / "score.json").read_text())
    assert score["label"] == "sb3-dqn-s0" and score["track"] == "oval"


def test_a_folder_of_another_row_is_refused(tmp_path):
    row = Row(AGENTS["sb3-dqn"], "oval", 0, 1000)
    folder = row.folder(tmp_path)
    folder.mkdir(parents=True)
    (folder / "row.json").write_text(json.dumps({**row.spec(), "steps": 2000}))
    with pytest.raises(ValueError, match="steps: 2000 there, 1000 here"):
        run_row(row, tmp_path)


def test_an_unreadable_checkpoint_is_named_with_the_fix(tmp_path):
    require_module("stable_baselines3", "bench")
    row = Row(_tiny("sb3-dqn"), "oval", 0, 1000)
    folder = row.folder(tmp_path)
    folder.mkdir(parents=True)
    (folder / "row.json").write_text(json.dumps(row.spec()))
    (folder / baseline_sb3.CHECKPOINT).write_bytes(b"PK\x03\x04 cut short by a full disk")
    with pytest.raises(ValueError, match=r"checkpoint\.zip cannot be read .*delete it to start"):
        run_row(row, tmp_path)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["run", "sb3-a2c", "--track", "paper", "--seed", "0"], "unknown agent 'sb3-a2c'"),
        (["run", "sb3-dqn", "--track", "moon", "--seed", "0"], "unknown track 'moon'"),
        (["run", "sb3-dqn", "--track", "paper", "--seed", "0", "--steps", "0"], "must be > 0"),
        (["run", "sb3-dqn", "--track", "paper", "--seed", "0", "--steps", "-5"], "must be > 0"),
        (["run", "sb3-dqn", "--track", "paper", "--seed", "0", "--steps", "1e5"], "whole number"),
        (["run", "sb3-dqn", "--track", "paper", "--seed", "-1"], "seed must be >= 0"),
        (["all", "--agents", "ppo"], "choose from sb3-dqn, sb3-ppo"),
        (["all", "--jobs", "0"], "--jobs must be > 0"),
    ],
)
def test_bad_arguments_say_what_is_wrong(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        baselines.main(argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_bad_checkpoint_period(tmp_path, capsys):
    argv = ["run", "sb3-dqn", "--track", "oval", "--seed", "0", "--checkpoint-seconds", "0"]
    assert baselines.main([*argv, "--out", str(tmp_path)]) == 2
    assert "--checkpoint-seconds must be > 0" in capsys.readouterr().err


def test_commands_one_per_row(capsys):
    assert baselines.main(["commands", "--steps", "1234"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == len(set(lines)) == len(AGENTS) * 2 * 3
    for line in lines:
        argv = line.split()[2:]  # python benchmarks/baselines.py ...
        a = baselines.parser().parse_args(argv)
        assert a.command == "run" and a.steps == 1234 and a.track in ("paper", "technical")


def test_zoo_settings_become_sb3_arguments():
    require_module("stable_baselines3", "bench")
    from stable_baselines3.common.utils import LinearSchedule

    sac = sb3_kwargs(AGENTS["sb3-sac"])
    assert isinstance(sac["learning_rate"], LinearSchedule)
    assert sac["learning_rate"](1.0) == pytest.approx(7.3e-4) and sac["learning_rate"](0.0) == 0
    assert sac["policy_kwargs"] == {"net_arch": [400, 300]}
    assert AGENTS["sb3-ppo"].hyperparameters == AGENTS["sb3-ppo-continuous"].hyperparameters
    assert {a.continuous for a in AGENTS.values() if a.algorithm == "PPO"} == {False, True}
    with pytest.raises(ValueError, match="not an SB3 agent"):
        sb3_kwargs(AGENTS["mjdrive-dqn"])


# ----------------------------------------------------------------------------- the table
def _fabricate(out, agent: str, track: str, seed: int, score: float, **extra) -> None:
    """A scored row as run_row leaves it, with made-up numbers (the table's input)."""
    row = Row(AGENTS[agent], track, seed, 500_000)
    folder = row.folder(out)
    folder.mkdir(parents=True)
    (folder / "row.json").write_text(json.dumps({**row.spec(), **extra.pop("spec", {})}))
    lap = extra.pop("lap", None)
    result = {
        "label": row.name, "track": track, "score": score, "completion_rate": 0.5,
        "completion_rate_jittered_fixed": extra.pop("fixed", 0.5),
        "completion_rate_unseen_starts": extra.pop("unseen", 0.5),
        "lap_min_median": lap, "lap_min_iqr": None if lap is None else [lap, lap],
        "failed_distance_median": 100.0, "bound_lap_min": 9.3, "episodes": 20, "seed": 0,
        "versions": {"env": 1, "mjdrive": "0.2.0", "mujoco": "4.0.1"},
    }  # fmt: skip
    names = ["score.json"] + (["score-best.json"] if agent == "mjdrive-dqn" else [])
    for name in names:
        (folder / name).write_text(json.dumps(result))
    train = {"finished": True, "env_steps": 500_000 + seed, "wall_time_s": 600.0 * (seed + 1),
             "machine": {"cpu": "AMD EPYC", "cores": 2}}  # fmt: skip
    (folder / "train.json").write_text(json.dumps(train))


def test_table_aggregates_the_seeds(tmp_path):
    require_module("rliable", "stats")
    from mjdrive.analysis.stats import aggregate

    out = tmp_path / "rows"
    for seed, (s, lap) in enumerate([(0.1, 20.0), (0.2, None), (0.6, 30.0)]):
        _fabricate(out, "sb3-dqn", "paper", seed, s, lap=lap, fixed=seed / 2, unseen=1.0)
    _fabricate(out, "sb3-sac", "technical", 1, 0.05)
    readme = tmp_path / "README.md"
    readme.write_text("intro\n<!-- baselines:top -->\nold\n<!-- /baselines:top -->\nend\n")
    md = baselines_table.write_page(out, tmp_path / "BASELINES.md", steps=123, readme=readme)
    page = md.read_text()

    agg = aggregate([0.1, 0.2, 0.6])
    assert agg["iqm"] == pytest.approx(0.3)  # 3 seeds: the IQM trims nothing
    line = next(x for x in page.splitlines() if x.startswith("| SB3 DQN | **"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == f"**0.300** [{agg['iqm_ci_low']:.3f}, {agg['iqm_ci_high']:.3f}], 3 seeds"
    assert cells[2] == "0: 0.100 / 1: 0.200 / 2: 0.600"
    assert cells[3] == "50% / 100%"  # jittered fixed (0, 0.5, 1) and unseen, means over seeds
    assert cells[4] == "25.00 (2 of 3 seeds)"
    assert cells[5] == "0.50 M" and cells[6] == "20 min (median)"
    assert cells[7] == "AMD EPYC, 2 cores"
    assert "--seed S --steps 500000" in cells[8]  # the rows' own budget, not --steps 123
    assert "500 000 env steps per row" in page
    sac = next(x for x in page.splitlines() if x.startswith("| SB3 SAC | **"))
    assert "**0.050** [0.050, 0.050], 1 seed |" in sac
    assert page.count("| not yet run |") == 2 * 6 - 2  # 2 tracks x 6 lines, 2 of them scored
    top = readme.read_text()
    assert top.startswith("intro\n<!-- baselines:top -->\n| track |") and "old" not in top
    assert top.index("| paper | SB3 DQN (discrete) | **0.300**") < top.index("| technical |")
    assert top.endswith("<!-- /baselines:top -->\nend\n")


def test_table_without_rows_says_not_yet_run(tmp_path):
    md = baselines_table.write_page(tmp_path / "none", tmp_path / "B.md", steps=500_000)
    page = md.read_text()
    assert (
        page.count("| not yet run |") == 2 * 6
    )  # 2 tracks x (3 discrete + 2 continuous + best.pt)
    assert "python benchmarks/baselines.py run sb3-sac --track technical --seed 2" in page


def test_table_refuses_rows_of_two_budgets(tmp_path, capsys):
    _fabricate(tmp_path, "sb3-dqn", "paper", 0, 0.1)
    _fabricate(tmp_path, "sb3-ppo", "paper", 0, 0.1, spec={"steps": 1000})
    argv = ["table", "--out", str(tmp_path), "--md", str(tmp_path / "B.md")]
    assert baselines.main(argv) == 2
    assert "several budgets (1000, 500000 env steps)" in capsys.readouterr().err


def test_the_page_has_every_row_and_the_readme_its_top_rows():
    """docs/BASELINES.md lists the command of every row; the README links it and holds the
    markers between which the table command writes its top rows."""
    root = baselines.SCRIPT.parents[1]
    page = (root / "docs" / "BASELINES.md").read_text()
    for row in baselines.plan(list(AGENTS), baselines.TRACKS, baselines.SEEDS, 1):
        prefix = row.command().split(" --steps")[0]
        assert f"{prefix} --steps" in page, prefix
    readme = (root / "README.md").read_text()
    assert "docs/BASELINES.md" in readme
    assert readme.index(baselines_table.README_MARKERS[0]) < readme.index(
        baselines_table.README_MARKERS[1]
    )


def test_status_of_a_row(tmp_path):
    row = Row(AGENTS["mjdrive-dqn"], "oval", 0, 100)
    assert row_status(row, tmp_path) == "new"
    folder = row.folder(tmp_path)
    folder.mkdir(parents=True)
    (folder / "row.json").write_text("{}")
    assert row_status(row, tmp_path) == "started"
    (folder / "train.json").write_text(json.dumps({"finished": True}))
    assert row_status(row, tmp_path) == "trained"
    (folder / "score.json").write_text("{}")
    assert row_status(row, tmp_path) == "scored"  # a run too short to evaluate: no best.pt
    (folder / "best.pt").write_bytes(b"")
    assert row_status(row, tmp_path) == "trained"  # best.pt not yet scored
    (folder / "score-best.json").write_text("{trunc")  # a write cut short: score it again
    assert row_status(row, tmp_path) == "trained"
    (folder / "score-best.json").write_text("{}")
    assert row_status(row, tmp_path) == "scored"
    assert baseline_runs.SCORE_BEST == "score-best.json"
