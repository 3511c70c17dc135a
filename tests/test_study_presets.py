"""Study configs: the presets, their round trip through ``mjdrive-train --config``, the
trainer's defaults, and the errors for overrides that cannot be."""

import dataclasses
import json

import pytest
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig, parse_args, read_config_file
from mjdrive.train.study.options import default_jobs
from mjdrive.train.study.presets import PRESETS, StudyConfig, make_study, preset

#: The learner of docs/RESULTS.md's "Three seeds per protocol with the MSE loss".
PAPER_TRACK_LEARNER = {
    "loss": "mse",
    "n_step": 3,
    "lr": 3e-4,
    "lr_decay_start": 650_000,
    "lr_decay_steps": 650_000,
    "lr_final": 3e-5,
    "target_update_interval": 1000,
    "exploration_episodes": 100,
    "eps_k_max": 3000,
    "eps_power": 2.0,
    "eval_every": 50,
}


def test_the_presets_are_the_documented_ones():
    assert {"paper", "paper-plain", "quick", "technical"} <= set(PRESETS)
    for name in PRESETS:
        study = preset(name)
        assert study.preset == name and isinstance(study, StudyConfig)


def test_mjdrive_train_defaults_are_the_learner_that_drove_the_paper_track():
    cfg, _, _ = parse_args(["--track", "paper", "--start", "dynamic"])
    assert {k: getattr(cfg, k) for k in PAPER_TRACK_LEARNER} == PAPER_TRACK_LEARNER
    # the paper preset adds only the study's budget and stops, not another learner
    assert not set(preset("paper").train) & set(PAPER_TRACK_LEARNER)


def test_paper_plain_is_the_papers_plain_learner():
    plain = preset("paper-plain").run_config("paper", "dynamic", 0, "runs")
    assert (
        plain.loss,
        plain.n_step,
        plain.lr,
        plain.lr_decay_steps,
        plain.exploration_episodes,
        plain.eps_k_max,
    ) == ("huber", 1, 1e-4, 0, 1000, 40_000)
    paper = preset("paper").run_config("paper", "dynamic", 0, "runs")
    differ = {
        f.name
        for f in dataclasses.fields(TrainConfig)
        if getattr(plain, f.name) != getattr(paper, f.name)
    }
    assert differ == {
        "loss",
        "n_step",
        "lr",
        "lr_decay_steps",
        "lr_decay_start",
        "lr_final",
        "target_update_interval",
        "exploration_episodes",
        "eps_k_max",
        "eval_every",
    }


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_every_preset_run_round_trips_through_mjdrive_train_config(name, tmp_path):
    study = preset(name)
    for protocol in study.protocols:
        cfg = study.run_config(study.tracks[0], protocol, 7, str(tmp_path))
        path = tmp_path / f"{protocol}.json"
        path.write_text(json.dumps(cfg.to_dict()))
        back, resume, given = parse_args(["--config", str(path)])
        assert back == cfg and resume is None and given == set(cfg.to_dict())
        # an option beside --config overrides the file, the rest stays
        lr, _, _ = parse_args(["--config", str(path), "--lr", "1e-3"])
        assert lr == dataclasses.replace(cfg, lr=1e-3)


def test_a_run_trained_from_its_config_file_saves_that_config(tmp_path):
    study = preset(
        "quick",
        train={
            "max_wall_time": 0.0,
            "max_env_steps": 240,
            "num_envs": 2,
            "hidden": (16,),
            "learning_starts": 64,
            "batch_size": 16,
            "buffer_size": 1000,
            "eval_every": 2,
            "tensorboard": False,
        },
    )
    cfg = study.run_config("oval", "dynamic", 0, str(tmp_path))
    path = tmp_path / "run.json"
    path.write_text(json.dumps(cfg.to_dict()))
    assert dqn.main(["--config", str(path)]) == 0
    assert json.loads((tmp_path / "dynamic-s0" / "config.json").read_text()) == cfg.to_dict()


def test_a_partial_config_file_takes_the_defaults(tmp_path):
    path = tmp_path / "few.json"
    path.write_text('{"lr": 0.001, "hidden": [32, 32]}')
    cfg, _, given = parse_args(["--config", str(path), "--start", "dynamic"])
    assert cfg == TrainConfig(lr=1e-3, hidden=(32, 32), start="dynamic")
    assert given == {"lr", "hidden", "start"}


@pytest.mark.parametrize(
    "text, match",
    [
        ('{"learning_rate": 0.001}', r"unknown config field\(s\) \['learning_rate'\]"),
        ('{"lr": "fast"}', "'lr'='fast' must be a number"),
        ('{"n_step": 2.5}', "'n_step'=2.5 must be an integer"),
        ('{"double_dqn": 1}', "'double_dqn'=1 must be true or false"),
        ('{"hidden": [64, "x"]}', "'hidden'.*list of integers"),
        ('{"lr": -1}', "'lr'=-1.0 must be a positive learning rate"),
        ("[1, 2]", "must hold a JSON object"),
        ("{not json", "not a readable JSON file"),
    ],
)
def test_a_bad_config_file_gets_a_clear_error(tmp_path, text, match, capsys):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(ValueError, match=match):
        parse_args(["--config", str(path)])
    assert dqn.main(["--config", str(path)]) == 2  # mjdrive-train: exit 2, the same message
    assert "mjdrive-train: error:" in capsys.readouterr().err
    with pytest.raises(ValueError, match="no such file"):
        read_config_file(str(tmp_path / "missing.json"))


def test_resuming_an_old_run_keeps_the_learner_it_was_trained_with(tmp_path):
    """A config.json from before --loss and --n-step existed: Huber, 1-step, no decay."""
    run = tmp_path / "old"
    run.mkdir()
    old = {
        k: v
        for k, v in TrainConfig(name="old", runs_dir=str(tmp_path)).to_dict().items()
        if k
        not in ("loss", "n_step", "lr_decay_steps", "lr_decay_start", "lr_final", "pin_learner")
    }
    (run / "config.json").write_text(json.dumps(old))
    cfg, _, _ = parse_args(["--resume", str(run)])
    assert (cfg.loss, cfg.n_step, cfg.lr_decay_steps) == ("huber", 1, 0)
    assert cfg.pin_learner is False  # it ran before --pin-learner, on cores the OS chose


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"train": {"seed": 3}}, r"\['seed'\] are set per run.*--seeds"),
        ({"train": {"track": "oval"}}, "--tracks for track"),
        ({"train": {"learning_rate": 1.0}}, "unknown config field"),
        ({"train": {"lr": 0.0}}, "'lr'=0.0 must be a positive learning rate"),
        ({"seeds": 0}, "'seeds'=0"),
        ({"protocols": ("random",)}, "'protocols'"),
        ({"tracks": ("nowhere",)}, "'nowhere' is neither a shipped track"),
        ({"budget": 3}, r"unknown study field\(s\) \['budget'\]"),
        ({"protocol_train": {"random": {"lr": 1e-3}}}, r"unknown protocol\(s\) \['random'\]"),
        ({"protocol_train": {"fixed": {"seed": 1}}}, r"\['seed'\] are set per run"),
        ({"protocol_train": {"fixed": {"lr": -1}}}, "'lr'=-1.0 must be a positive"),
        ({"protocol_train": {"fixed": 3600}}, "must map a protocol to its trainer overrides"),
    ],
)
def test_a_study_override_that_cannot_be_is_named(overrides, match):
    with pytest.raises(ValueError, match=match):
        preset("quick", **overrides)


def test_a_recorded_study_rebuilds_with_overrides():
    study = preset("quick", seeds=1, train={"lr": 1e-3})
    again = make_study(json.loads(json.dumps(study.to_dict())), first_seed=4)
    assert again == dataclasses.replace(study, first_seed=4)
    with pytest.raises(ValueError, match="unknown preset"):
        preset("fast")


def test_the_reference_study_runs_the_papers_dynamic_start_and_the_published_fixed_runs():
    study = preset("reference")
    dynamic = study.run_config("paper", "dynamic", 0, "runs")
    fixed = study.run_config("paper", "fixed", 0, "runs")
    assert dynamic.max_wall_time == fixed.max_wall_time == 3600.0
    assert dynamic.task_kwargs == {"fixed_start_fraction": 0.0}  # every start along the track
    assert (dynamic.fine_tune_eps, dynamic.fine_tune_policy_ema) == (-1.0, 1e-5)
    # the fixed runs as the 2026-12-18 study ran them
    assert fixed.task_kwargs == {"fixed_start_fraction": 0.1}
    assert (fixed.fine_tune_eps, fixed.fine_tune_policy_ema, fixed.policy_ema) == (-1.0, 0.0, 3e-5)
    # an option given for the whole study applies to every run, over a protocol's own value
    short = preset("reference", train={"max_wall_time": 60.0, "fine_tune_policy_ema": 2e-5})
    for p in ("fixed", "dynamic"):
        cfg = short.run_config("paper", p, 0, "runs")
        assert (cfg.max_wall_time, cfg.fine_tune_policy_ema) == (60.0, 2e-5)
    # and a recorded study keeps its protocols' overrides
    again = make_study(json.loads(json.dumps(study.to_dict())))
    assert again == study and again.protocol_train == study.protocol_train
    assert again.protocol_train["dynamic"]["fine_tune_policy_ema"] == 1e-5


def test_the_reference_study_runs_with_its_documented_settings():
    """Every setting docs/RESULTS.md gives the reference agent, by value (the budgets are
    checked above): a changed preset must change this test too."""
    study = preset("reference")
    assert (study.tracks, study.protocols, study.seeds, study.first_seed) == (
        ("paper",),
        ("fixed", "dynamic"),
        5,
        0,
    )
    assert (
        study.generalization,
        study.generalization_seconds,
        study.generalization_starts,
        study.generalization_randomized,
        study.generalization_jittered,
    ) == (True, 0.0, 20, 3, 20)
    assert study.train == {
        "max_episodes": 0,
        "progress": False,
        "torch_threads": 1,
        "checkpoint_every": 500,
        "checkpoint_every_seconds": 300.0,
        "mode": "async",
        "max_wall_time": 3600.0,
        "fine_tune_episodes": 5000,
        "policy_ema": 3e-5,
        "fine_tune_eps": -1.0,
        "eval_starts": 8,
        "best_by": "starts",
    }
    assert study.protocol_train == {
        "fixed": {"task_kwargs": {"fixed_start_fraction": 0.1}},
        "dynamic": {"task_kwargs": {"fixed_start_fraction": 0.0}, "fine_tune_policy_ema": 1e-5},
    }
    assert default_jobs("reference") == 1  # one run at a time with the whole machine
    own = {
        "fixed": ({"fixed_start_fraction": 0.1}, 0.0),
        "dynamic": ({"fixed_start_fraction": 0.0}, 1e-5),
    }
    for protocol, minutes in (("fixed", 60), ("dynamic", 60)):
        cfg = study.run_config("paper", protocol, 3, "runs")
        assert (cfg.track, cfg.start, cfg.seed, cfg.name, cfg.runs_dir) == (
            "paper",
            protocol,
            3,
            f"{protocol}-s3",
            "runs",
        )
        assert cfg.max_wall_time == 60.0 * minutes and cfg.max_episodes == 0
        assert (cfg.mode, cfg.policy_ema, cfg.fine_tune_eps) == ("async", 3e-5, -1.0)
        assert (cfg.task_kwargs, cfg.fine_tune_policy_ema) == own[protocol]
        assert (cfg.fine_tune_episodes, cfg.eval_starts, cfg.best_by) == (5000, 8, "starts")
        assert (cfg.torch_threads, cfg.checkpoint_every, cfg.checkpoint_every_seconds) == (
            1,
            500,
            300.0,
        )
        assert cfg.progress is False
        # the learner is the trainer's default, the one that drove the paper track
        assert {k: getattr(cfg, k) for k in PAPER_TRACK_LEARNER} == PAPER_TRACK_LEARNER
