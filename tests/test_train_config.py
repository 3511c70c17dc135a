"""Config validation (by group and across groups), the generated CLI, loading old configs,
and clear errors for bad checkpoints."""

import dataclasses
import glob
import inspect
import json
import os
from pathlib import Path

import pytest
import torch
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import (
    BEFORE_FIELD,
    GROUPS,
    TrainConfig,
    build_parser,
    field_docs,
    options_table,
    parse_args,
)
from mjdrive.train.config.learner_groups import ReplayConfig
from mjdrive.train.config.run_groups import EnvConfig, StopConfig
from mjdrive.train.policies.torch_policy import load_policy
from mjdrive.train.runs.checkpoint import CheckpointError, load_checkpoint

TINY = dict(
    num_envs=2,
    hidden=(16,),
    buffer_size=2000,
    learning_starts=64,
    batch_size=32,
    exploration_episodes=2,
    eps_k_max=10,
    max_episodes=4,
    eval_every=2,
    checkpoint_every=2,
    progress=False,
    tensorboard=False,
)


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("lr", -1e-3, "'lr'.*positive"),
        ("lr", float("nan"), "'lr'"),
        ("eps_min", 1.5, "'eps_min'"),
        ("eps_start", -0.1, "'eps_start'"),
        ("start", "random", "'start'.*fixed.*dynamic"),
        ("batch_size", 5000, "'batch_size'.*buffer_size"),
        ("gamma", 1.2, "'gamma'"),
        ("tau", 0.0, "'tau'"),
        ("num_envs", 0, "'num_envs'.*positive"),
        ("hidden", (), "'hidden'"),
        ("hidden", (64, -1), "'hidden'"),
        ("eps_k_max", 500, "'eps_k_max'.*exploration_episodes"),
        ("eps_power", 0.0, "'eps_power'"),
        ("device", "tpu", "'device'"),
        ("fine_tune_eps", 2.0, "'fine_tune_eps'"),
        ("eps_unit", "minute", "'eps_unit'"),
        ("max_wall_time", -5.0, "'max_wall_time'"),
        ("lr_decay_steps", -1, "'lr_decay_steps'.*>= 0"),
        ("lr_decay_start", -10, "'lr_decay_start'.*>= 0"),
        ("loss", "l1", "'loss'.*huber.*mse"),
    ],
)
def test_bad_values_raise_clear_error(field, value, match):
    cfg = TrainConfig(buffer_size=1000, exploration_episodes=1000)
    setattr(cfg, field, value)
    with pytest.raises(ValueError, match=match):
        cfg.validate()


def test_lr_final_above_lr_rejected_only_with_a_decay():
    TrainConfig(lr=1e-4, lr_final=1.0, lr_decay_steps=0).validate()  # no decay: unused
    with pytest.raises(ValueError, match="'lr_final'.*--lr-final"):
        TrainConfig(lr=1e-4, lr_final=1e-3, lr_decay_steps=1000).validate()


def test_loss_option_is_the_loss_the_learner_uses(tmp_path):
    """Same seed, same data: only the TD loss differs, so the learned weights must too."""
    weights = {}
    for loss in ("huber", "mse", "huber"):
        name = f"{loss}-{len(weights)}"
        cfg = TrainConfig(name=name, runs_dir=str(tmp_path), loss=loss, **TINY)
        dqn.train(cfg, env_fn=make_standin)
        weights[name] = load_checkpoint(tmp_path / name / "checkpoint.pt")["q_net"]
    a, b, c = weights.values()
    assert all(torch.equal(a[k], c[k]) for k in a)  # huber twice: identical
    assert not all(torch.equal(a[k], b[k]) for k in a)  # mse: a different update
    assert json.loads((tmp_path / "mse-1" / "config.json").read_text())["loss"] == "mse"


def test_never_ending_run_rejected():
    with pytest.raises(ValueError, match="never end"):
        TrainConfig(max_episodes=0).validate()


def test_every_field_documented_and_in_cli():
    docs = field_docs()
    names = [f.name for f in dataclasses.fields(TrainConfig)]
    assert set(docs) == set(names) and all(len(docs[n]) > 10 for n in names)
    helptext = build_parser().format_help()
    for n in names:
        assert "--" + n.replace("_", "-") in helptext
    for group in GROUPS:  # one --help section per group
        assert f"{group.title} ({group.__name__}):" in helptext


def test_help_needs_no_source_files(monkeypatch):
    """The help text is the fields' metadata: an install without .py sources keeps it."""

    def no_source(obj):
        raise OSError("could not get source code")

    monkeypatch.setattr(inspect, "getsource", no_source)
    monkeypatch.setattr(inspect, "getsourcelines", no_source)
    assert field_docs()["lr"].startswith("Adam learning rate")
    assert "Adam learning rate" in build_parser().format_help()


#: Every field option of mjdrive-train before the config was split into groups (issue #33):
#: users' commands and the study presets pass them, so each keeps its name, kind and default.
#: (--help, --resume and --config are the parser's own.)
CLI_FLAGS = {
    "--name": ("str", ""),
    "--runs-dir": ("str", "runs"),
    "--seed": ("int", 0),
    "--checkpoint-every": ("int", 500),
    "--checkpoint-every-seconds": ("float", 120.0),
    "--save-buffer": ("bool", True),
    "--tensorboard": ("bool", True),
    "--progress": ("bool", True),
    "--device": ("str", "auto"),
    "--torch-threads": ("int", 1),
    "--mode": ("str", "sync"),
    "--async-learner": ("str", "process"),
    "--weight-sync-every": ("int", 10),
    "--max-update-lag": ("int", 100),
    "--pin-learner": ("bool", True),
    "--env-id": ("str", ""),
    "--env-kwargs": ("json", {}),
    "--track": ("str", "paper"),
    "--start": ("str", "fixed"),
    "--task-kwargs": ("json", {}),
    "--environment-kwargs": ("json", {}),
    "--num-envs": ("int", 4),
    "--env-threads": ("int", 0),
    "--hidden": ("ints", (256, 256)),
    "--lr": ("float", 0.0003),
    "--lr-decay-steps": ("int", 650000),
    "--lr-decay-start": ("int", 650000),
    "--lr-final": ("float", 3e-05),
    "--max-grad-norm": ("float", 10.0),
    "--flush-denormal": ("bool", True),
    "--policy-ema": ("float", 0.0),
    "--gamma": ("float", 0.99),
    "--n-step": ("int", 3),
    "--double-dqn": ("bool", True),
    "--loss": ("str", "mse"),
    "--reward-scale": ("float", 1.0),
    "--target-update-interval": ("int", 1000),
    "--tau": ("float", 1.0),
    "--buffer-size": ("int", 1000000),
    "--batch-size": ("int", 128),
    "--learning-starts": ("int", 5000),
    "--train-freq": ("int", 4),
    "--gradient-steps": ("int", 1),
    "--eps-unit": ("str", "episode"),
    "--exploration-episodes": ("int", 100),
    "--eps-k-max": ("int", 3000),
    "--eps-power": ("float", 2.0),
    "--eps-start": ("float", 0.95),
    "--eps-min": ("float", 0.05),
    "--init-from": ("str", ""),
    "--fine-tune-lr": ("float", 0.0),
    "--fine-tune-eps": ("float", 0.01),
    "--fine-tune-episodes": ("int", -1),
    "--fine-tune-policy-ema": ("float", 0.0),
    "--start-priority": ("float", 0.0),
    "--start-priority-window": ("int", 10),
    "--start-priority-lead": ("float", 150.0),
    "--start-priority-spread": ("float", 100.0),
    "--max-episodes": ("int", 40000),
    "--max-env-steps": ("int", 0),
    "--max-wall-time": ("float", 0.0),
    "--eval-every": ("int", 50),
    "--eval-episodes": ("int", 1),
    "--eval-starts": ("int", 0),
    "--eval-test-tracks": ("int", 0),
    "--best-by": ("str", "fixed"),
    "--video-every": ("int", 0),
    "--video-frame-skip": ("int", 2),
    "--fused-adam": ("bool", True),
    "--fast-clip": ("bool", True),
    "--layer-cache": ("bool", True),
    "--compile-update": ("bool", False),
    "--numpy-actor": ("bool", True),
}


def test_cli_flags_keep_names_kinds_and_defaults():
    parser = build_parser()
    found = {}
    for a in parser._actions:
        if a.dest in ("help", "resume", "config"):
            continue
        if a.option_strings[-1].startswith("--no-"):
            assert a.option_strings == [
                "--" + a.dest.replace("_", "-"),
                "--no-" + a.dest.replace("_", "-"),
            ]
            kind = "bool"
        elif a.metavar == "JSON":
            kind = "json"
        elif a.nargs == "+":
            kind = "ints"
        else:
            kind = a.type.__name__
        found[a.option_strings[0]] = (kind, getattr(TrainConfig(), a.dest))
        assert a.choices is None  # the names are checked by validate, with the fix
    assert found == CLI_FLAGS


def test_groups_make_up_the_flat_config():
    """GROUPS partitions the fields, in TrainConfig's field order; the bases agree."""
    assert TrainConfig.__bases__ == tuple(reversed(GROUPS))
    per_group = [f.name for g in GROUPS for f in dataclasses.fields(g)]
    assert per_group == [f.name for f in dataclasses.fields(TrainConfig)]
    assert len(set(per_group)) == len(per_group)
    cfg = TrainConfig(lr=1e-3, track="oval")
    assert cfg.lr == 1e-3 and cfg.to_dict()["track"] == "oval"  # flat attributes and JSON


def test_each_group_validates_itself():
    ReplayConfig(batch_size=32, buffer_size=64).validate()
    with pytest.raises(ValueError, match="'batch_size'=128 must be <= buffer_size=64"):
        ReplayConfig(buffer_size=64).validate()
    with pytest.raises(ValueError, match="'max_wall_time'"):
        StopConfig(max_wall_time=-1.0).validate()
    EnvConfig(env_id="CartPole-v1").validate()
    with pytest.raises(ValueError, match="'track'='oval'.*--env-id CartPole-v1.*drop --track"):
        EnvConfig(env_id="CartPole-v1", track="oval").validate()


@pytest.mark.parametrize(
    "field,value,match",
    [
        ("lr", "1e-3", "'lr'.*a number"),
        ("num_envs", 2.5, "'num_envs'.*an integer"),
        ("double_dqn", 1, "'double_dqn'.*true or false"),
        ("task_kwargs", [1], "'task_kwargs'.*JSON object"),
        ("mode", "parallel", r"'mode'.*\['sync', 'async'\] \(--mode sync\|async\)"),
    ],
)
def test_wrong_types_and_names_are_clear_errors(field, value, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**{field: value}).validate()


@pytest.mark.parametrize(
    "argv,flag",
    [
        (["--track", "oval"], "--track"),
        (["--track", "paper"], "--track"),  # the default, given: refused as well
        (["--start", "dynamic"], "--start"),
        (["--task-kwargs", "{}"], "--task-kwargs"),
    ],
)
def test_env_id_refuses_the_mjdrive_task_options(argv, flag, capsys):
    with pytest.raises(
        ValueError, match=f"mjdrive task, which --env-id CartPole-v1 replaces: drop {flag}"
    ):
        parse_args(["--env-id", "CartPole-v1", *argv])
    assert dqn.main(["--env-id", "CartPole-v1", *argv]) == 2
    assert f"drop {flag}" in capsys.readouterr().err
    with pytest.raises(ValueError, match="--env-id CartPole-v1 replaces"):
        TrainConfig(env_id="CartPole-v1", track="oval").validate()


@pytest.mark.parametrize(
    "task_kwargs,match",
    [
        ({"num_tracks": 0}, "num_tracks \\(tracks in the set\\) must be an integer >= 1"),
        ({"difficulty": "insane"}, "difficulty must be"),
        ({"track_length": 5.0}, "length must be a loop length"),
        ({"cache_size": 0}, "cache_size"),
        ({"split": "test"}, "keeps 'test' for evaluation"),
    ],
)
def test_procgen_track_sets_are_checked_with_the_config(task_kwargs, match, capsys):
    with pytest.raises(ValueError, match=f"'task_kwargs'.*{match}"):
        TrainConfig(track="procgen", task_kwargs=task_kwargs).validate()
    argv = ["--track", "procgen", "--task-kwargs", json.dumps(task_kwargs)]
    assert dqn.main(argv) == 2
    assert "--track procgen" in capsys.readouterr().err


def test_eval_test_tracks_needs_procgen():
    TrainConfig(track="procgen", task_kwargs={"num_tracks": 10}, eval_test_tracks=20).validate()
    with pytest.raises(ValueError, match="'eval_test_tracks'=3 needs --track procgen"):
        TrainConfig(track="oval", eval_test_tracks=3).validate()


def _saved_configs() -> list[tuple[str, dict]]:
    """The config of every run recorded in the repository: the committed study summaries
    (docs/results/*/summary.json) and the shipped policies' cards (mjdrive/pretrained/)."""
    root = Path(__file__).resolve().parents[1]
    found = []
    for path in sorted(glob.glob(str(root / "docs/results/*/summary.json"))):
        summary = json.loads(Path(path).read_text())
        runs = [r for r in summary["runs"] if "train_settings" in r]
        found += [(f"{path}:{r['run']}", r["train_settings"]) for r in runs]
    for path in sorted(glob.glob(str(root / "mjdrive/pretrained/*.json"))):
        found.append((path, json.loads(Path(path).read_text())["training"]["config"]))
    return found


def test_old_saved_configs_still_load():
    """Configs written by older trainers load and validate, as a resume loads them (the
    fields they lack from BEFORE_FIELD), every saved value kept."""
    configs = _saved_configs()
    assert len(configs) >= 20
    for where, saved in configs:
        cfg = TrainConfig.from_dict({**BEFORE_FIELD, **saved}).validate()
        loaded = cfg.to_dict()
        assert all(loaded[k] == v for k, v in saved.items()), where


def test_training_md_lists_every_option_as_generated():
    """docs/TRAINING.md's option tables are options_table()'s output (no copy to drift)."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "TRAINING.md").read_text()
    assert options_table() in text


def test_cli_parsing_and_json_round_trip(tmp_path):
    cfg, resume, given = parse_args(
        [
            "--start",
            "dynamic",
            "--task-kwargs",
            '{"start_period": 10, "lateral_jitter": 0.5}',
            "--hidden",
            "64",
            "32",
            "--no-double-dqn",
            "--runs-dir",
            str(tmp_path),
        ]
    )
    assert cfg.start == "dynamic" and cfg.task() == "dynamic_start"
    assert cfg.task_kwargs == {"start_period": 10, "lateral_jitter": 0.5}
    assert cfg.hidden == (64, 32) and cfg.double_dqn is False and resume is None
    assert given == {"start", "task_kwargs", "hidden", "double_dqn", "runs_dir"}
    assert TrainConfig.from_dict(json.loads(json.dumps(cfg.to_dict()))) == cfg
    with pytest.raises(ValueError, match="unknown config field"):
        TrainConfig.from_dict({"learning_rate": 1.0})


def test_cli_bad_value_exit_code_2(capsys):
    assert dqn.main(["--lr", "-1"]) == 2
    err = capsys.readouterr().err
    assert "'lr'" in err and "positive" in err
    with pytest.raises(SystemExit):
        parse_args(["--task-kwargs", "[1, 2]"])


def test_corrupt_and_mismatched_checkpoints(tmp_path):
    cfg = TrainConfig(name="r", runs_dir=str(tmp_path), **TINY)
    dqn.train(cfg, env_fn=make_standin)
    run = tmp_path / "r"
    ckpt = run / "checkpoint.pt"
    # refuse to overwrite an existing run
    with pytest.raises(ValueError, match="--resume"):
        dqn.train(cfg, env_fn=make_standin)
    # different widths
    other = TrainConfig(**{**cfg.to_dict(), "hidden": (32, 32), "max_episodes": 8})
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt.*hidden.*\[16\].*\[32, 32\]"):
        dqn.train(other, resume=True, env_fn=make_standin)
    # different observation size
    from mjdrive.train.runs.checkpoint import check_compatible

    with pytest.raises(CheckpointError, match="obs_dim: checkpoint 10 vs run 12"):
        check_compatible(ckpt, load_checkpoint(ckpt), obs_dim=12, n_actions=7, hidden=(16,))
    # truncated file
    data = ckpt.read_bytes()
    ckpt.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match=r"checkpoint\.pt is corrupt or truncated.*delete"):
        dqn.train(
            TrainConfig(**{**cfg.to_dict(), "max_episodes": 8}), resume=True, env_fn=make_standin
        )
    with pytest.raises(CheckpointError, match="corrupt"):
        load_policy(ckpt)
    # not a checkpoint at all
    bogus = tmp_path / "bogus.pt"
    torch.save({"hello": 1}, bogus)
    with pytest.raises(CheckpointError, match="not a mjdrive.train checkpoint"):
        load_checkpoint(bogus)
    with pytest.raises(CheckpointError, match="does not exist"):
        load_checkpoint(tmp_path / "missing.pt")
    # the CLI turns these into exit code 2 with the message
    assert dqn.main(["--resume", str(tmp_path / "nowhere")]) == 2
    # best.pt is still fine and loads as a greedy policy
    pol = load_policy(run / "best.pt")
    assert 0 <= pol([0.5] * 10) < 7
    assert not any(n.startswith(".") and n.endswith(".tmp") for n in os.listdir(run))


def test_cuda_without_gpu_is_a_clear_error(capsys):
    if torch.cuda.is_available():
        pytest.skip("a GPU is present")
    assert (
        dqn.main(
            [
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
