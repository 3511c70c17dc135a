"""Config validation, the generated CLI, and clear errors for bad checkpoints."""

import json
import os

import pytest
import torch
from helpers import make_standin
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig, build_parser, field_docs, parse_args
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
    import dataclasses

    docs = field_docs()
    names = [f.name for f in dataclasses.fields(TrainConfig)]
    assert set(docs) == set(names), set(names) - set(docs)
    helptext = build_parser().format_help()
    for n in names:
        assert "--" + n.replace("_", "-") in helptext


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
