"""--start-priority in the trainer: the failures of the last evaluations reach the training
envs from the first traversal on (and not before), the window is checkpointed, bad settings
are clear errors. The env's draw itself: tests/test_start_focus.py; the exact resume:
tests/test_resume_real.py."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from helpers import TINY_TRAIN, StandInTrack, traversed_from_the_start
from mjdrive.train import dqn
from mjdrive.train.config import TrainConfig, parse_args
from mjdrive.train.runs.checkpoint import load_checkpoint
from mjdrive.train.runs.start_priority import StartPriority, failure_arcs

from mjdrive.centerline import load_track
from mjdrive.vector import TrackVectorEnv

OVAL = load_track("oval").length
LEAD, SPREAD = 30.0, 20.0
#: The real env on the oval, dynamic starts, 3 s episodes: no drive gets round, so every
#: evaluation fails somewhere; the lead and spread fit the 174 m loop.
RUN = dict(
    TINY_TRAIN,
    num_envs=2,
    track="oval",
    start="dynamic",
    task_kwargs={"time_limit": 3.0},
    env_threads=1,
    tensorboard=False,
    max_episodes=30,
    eval_every=5,
    start_priority_lead=LEAD,
    start_priority_spread=SPREAD,
    start_priority_window=3,
)


def _rows(path) -> list[dict]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _record_focus(monkeypatch) -> list:
    """Every ``set_start_focus`` call of the training envs: ``(arcs, share, lead, spread)``."""
    calls, real = [], TrackVectorEnv.set_start_focus

    def record(self, arcs, share, lead, spread):
        calls.append((list(arcs), share, lead, spread))
        real(self, arcs, share, lead, spread)

    monkeypatch.setattr(TrackVectorEnv, "set_start_focus", record)
    return calls


def test_the_trainer_hands_the_failures_to_the_envs(tmp_path, monkeypatch):
    traversed_from_the_start(monkeypatch)
    calls = _record_focus(monkeypatch)
    cfg = TrainConfig(name="r", runs_dir=str(tmp_path), start_priority=0.9, eval_starts=2, **RUN)
    dqn.train(cfg)
    run = tmp_path / "r"
    evals, episodes = _rows(run / "eval.csv"), _rows(run / "metrics.csv")
    assert len(evals) == 6 and all(r["completed"] == "0" for r in evals)
    # one check of the values at the start, then one hand-over per evaluation
    assert calls[0] == ([], 0.9, LEAD, SPREAD) and len(calls) == 1 + len(evals)
    for i, (row, (arcs, share, lead, spread)) in enumerate(zip(evals, calls[1:], strict=True)):
        assert (share, lead, spread) == (0.9, LEAD, SPREAD)
        assert int(row["start_priority_arcs"]) == len(arcs)
        # the window: the last 3 evaluations' failures, each the fixed drive's and those of
        # the two --eval-starts drives that did not complete, the fixed one where it ended
        failed = [3 - int(r["starts_completed"]) for r in evals[max(i - 2, 0) : i + 1]]
        assert len(arcs) == sum(failed)
        assert arcs[-failed[-1]] == pytest.approx(float(row["distance"]), rel=1e-5)
    # the starts of episodes begun after an evaluation lie mostly just before its failures
    # (90 % of the draws; a uniform start lands in three 20 m stretches about a third as often)
    first = int(evals[0]["episode"]) + 2 * cfg.num_envs  # those begun before it ended
    late = [r for r in episodes if int(r["episode"]) > first]
    arcs = np.array([a for c in calls[1:] for a in c[0]])
    s = np.array([float(r["start_arc_length"]) for r in late])
    near = ((arcs[None, :] - LEAD - s[:, None]) % OVAL <= SPREAD + 1e-6).any(axis=1)
    assert len(late) > 15 and near.mean() > 0.8
    # the checkpoint holds the window: the last evaluations' arcs, as handed over
    window = load_checkpoint(run / "checkpoint.pt")["start_priority"]
    assert window["active"] and sum(window["window"], []) == pytest.approx(calls[-1][0])


def test_before_the_first_traversal_nothing_changes(tmp_path, monkeypatch):
    calls = _record_focus(monkeypatch)
    kw = dict(RUN, max_episodes=20, runs_dir=str(tmp_path))
    dqn.train(TrainConfig(name="off", **kw))
    dqn.train(TrainConfig(name="on", start_priority=0.9, **kw))
    assert calls == [([], 0.9, LEAD, SPREAD)]  # the check; never a hand-over
    off, on = _rows(tmp_path / "off" / "metrics.csv"), _rows(tmp_path / "on" / "metrics.csv")
    for a, b in zip(off, on, strict=True):
        a.pop("wall_time"), b.pop("wall_time")
        assert a == b
    assert all(r["start_priority_arcs"] == "0" for r in _rows(tmp_path / "on" / "eval.csv"))
    assert "start_priority_arcs" not in _rows(tmp_path / "off" / "eval.csv")[0]


class FakeEnvs:
    """What StartPriority needs of the training envs, recording the hand-overs."""

    def __init__(self):
        self.calls = []

    def set_start_focus(self, arcs, share, lead, spread):
        self.calls.append(list(arcs))


def test_the_window_keeps_the_last_evaluations_and_round_trips():
    cfg = TrainConfig(start="dynamic", start_priority=0.3, start_priority_window=2)
    envs = FakeEnvs()
    p = StartPriority(cfg, envs)
    assert p.record([1.0, 2.0], traversed=False) == 0 and envs.calls == [[]]  # not yet
    assert p.record([], traversed=True) == 2 and envs.calls[-1] == [1.0, 2.0]
    assert p.record([5.0], traversed=True) == 1 and envs.calls[-1] == [5.0]  # [1, 2] aged out
    again = StartPriority(cfg, FakeEnvs())
    again.load_state_dict(p.state_dict())
    assert again.arcs() == [5.0] and again.envs.calls[-1] == [5.0] and again.active
    fresh = StartPriority(cfg, FakeEnvs())
    fresh.load_state_dict(None)  # a checkpoint from before the option
    assert fresh.arcs() == [] and not fresh.active


def test_failure_arcs_are_where_the_failed_drives_ended():
    drives = [
        {"completed": False, "distance": 120.0, "start_arc_length": 0.0},
        {"completed": True, "distance": 6843.5, "start_arc_length": 0.0},
        {"completed": False, "distance": 300.0, "start_arc_length": 6900.0},
        {"completed": False, "distance": float("nan"), "start_arc_length": 10.0},
    ]
    assert failure_arcs(drives) == [120.0, 7200.0]  # the env takes them modulo the loop


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(start_priority=1.0), r"'start_priority'=1.0 must be a share in \[0, 1\)"),
        (dict(start_priority=-0.1), r"'start_priority'=-0.1 must be a share"),
        (dict(start_priority=float("nan")), "'start_priority'=nan must be a share"),
        (dict(start_priority_lead=-5.0), "'start_priority_lead'=-5.0 must be >= 0 metres"),
        (dict(start_priority_spread=float("inf")), "'start_priority_spread'=inf must be >= 0"),
        (dict(start_priority_window=0), "'start_priority_window'=0 must be a positive integer"),
        (dict(start_priority=0.3, start="fixed"), "--start fixed draws none: give --start dyn"),
        (dict(start_priority=0.3, eval_every=0), "--eval-every 0 runs none"),
        (dict(start_priority=0.3, track="procgen"), "--track procgen drives many"),
        (
            dict(start_priority=0.3, start="fixed", env_id="CartPole-v1"),
            "must be 0 with --env-id CartPole-v1",
        ),
    ],
)
def test_bad_settings_are_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        TrainConfig(**{"start": "dynamic", **kw}).validate()


def test_the_flags_parse_and_a_bad_one_exits_2(capsys):
    cfg, _, _ = parse_args(
        ["--start", "dynamic", "--start-priority", "0.3", "--start-priority-lead", "80"]
    )
    assert (cfg.start_priority, cfg.start_priority_lead) == (0.3, 80.0)
    assert (cfg.start_priority_window, cfg.start_priority_spread) == (10, 100.0)
    assert dqn.main(["--start-priority", "0.3"]) == 2
    assert "give --start dynamic" in capsys.readouterr().err


def test_envs_that_cannot_take_a_focus_and_a_lead_past_the_track_are_refused(tmp_path):
    cfg = TrainConfig(name="a", runs_dir=str(tmp_path), start_priority=0.3, **RUN)
    with pytest.raises(ValueError, match="needs training envs that take a start focus"):
        dqn.train(cfg, env_fn=lambda start, seed: StandInTrack(start, seed))
    long = dict(RUN, start_priority_lead=150.0, start_priority_spread=100.0)
    cfg = TrainConfig(name="b", runs_dir=str(tmp_path), start_priority=0.3, **long)
    with pytest.raises(ValueError, match="--start-priority-lead 150 .* shorter than the track"):
        dqn.train(cfg)


@pytest.mark.slow
def test_the_actor_learner_hands_the_failures_over_too(tmp_path, monkeypatch):
    """--mode async: evaluations run in the background and are recorded in the actor's
    thread, which hands their failures to its envs."""
    traversed_from_the_start(monkeypatch)
    calls = _record_focus(monkeypatch)
    kw = dict(RUN, max_episodes=20, mode="async", async_learner="thread")
    dqn.train(TrainConfig(name="r", runs_dir=str(tmp_path), start_priority=0.5, **kw))
    evals = _rows(tmp_path / "r" / "eval.csv")
    assert len(evals) == 4 and len(calls) == 1 + len(evals)
    assert [int(r["start_priority_arcs"]) for r in evals] == [len(c[0]) for c in calls[1:]]
    assert all(n > 0 for n in (len(c[0]) for c in calls[1:]))
    window = load_checkpoint(tmp_path / "r" / "checkpoint.pt")["start_priority"]
    assert sum(window["window"], []) == pytest.approx(calls[-1][0])
