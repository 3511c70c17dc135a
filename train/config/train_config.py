"""``TrainConfig``: the groups of :mod:`.run_groups` and :mod:`.learner_groups` combined into
one flat dataclass, and how a saved config (a run's ``config.json``, a ``--config`` file)
becomes one.

Every field stays an attribute of the config itself (``cfg.lr``, ``cfg.track``) and a key of
the flat ``config.json``; the groups only decide where a field is declared, documented and
checked.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass
from typing import Any

from mjdrive.train.config.fields import ConfigGroup, coerce, field_default
from mjdrive.train.config.learner_groups import (
    ExplorationConfig,
    FineTuneConfig,
    NetworkConfig,
    ReplayConfig,
    SpeedConfig,
    TargetConfig,
)
from mjdrive.train.config.run_groups import (
    EnvConfig,
    EvalConfig,
    LoopConfig,
    RunConfig,
    StopConfig,
)

from mjdrive.procgen_env import PROCGEN_TRACK

__all__ = ["TrainConfig", "GROUPS", "BEFORE_FIELD", "check_fields", "read_config_file"]

#: The groups in the order ``mjdrive-train --help`` lists them (and config.json holds them).
GROUPS: tuple[type[ConfigGroup], ...] = (
    RunConfig,
    LoopConfig,
    EnvConfig,
    NetworkConfig,
    TargetConfig,
    ReplayConfig,
    ExplorationConfig,
    FineTuneConfig,
    StopConfig,
    EvalConfig,
    SpeedConfig,
)


# A dataclass collects the fields of its bases from the last base to the first: the bases are
# GROUPS reversed (tests/test_train_config.py checks that they agree).
@dataclass
class TrainConfig(
    SpeedConfig,
    EvalConfig,
    StopConfig,
    FineTuneConfig,
    ExplorationConfig,
    ReplayConfig,
    TargetConfig,
    NetworkConfig,
    EnvConfig,
    LoopConfig,
    RunConfig,
):
    """Everything a training run depends on; saved as ``runs/<name>/config.json``.

    The fields are declared, documented and checked in the groups (its bases, listed in
    :data:`GROUPS`); each is an attribute here (``cfg.lr``) and a key of the flat
    config.json.

    The defaults are the settings that drove the paper track (docs/RESULTS.md: MSE loss,
    3-step returns, lr 3e-4 decayed to 3e-5, eq. 9 over 3000 episodes); the paper's plain
    learner (Huber, 1-step, lr 1e-4, eq. 9 over 40 000 episodes) is the study preset
    ``paper-plain`` (:data:`mjdrive.train.study.presets.PRESETS`).
    """

    title = ""

    def run_name(self) -> str:
        """The run folder's name."""
        if self.name:
            return self.name
        if self.env_id:
            return f"{self.env_id.replace('/', '-')}-s{self.seed}"
        track = os.path.splitext(os.path.basename(self.track))[0]
        return f"{track}-{self.start}-s{self.seed}"

    def run_dir(self) -> str:
        """``<runs_dir>/<run_name>``."""
        return os.path.join(self.runs_dir, self.run_name())

    def task(self) -> str:
        """The mjdrive task name of :attr:`start`."""
        return f"{self.start}_start"

    def to_dict(self) -> dict:
        """JSON-ready flat dict (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict` (missing keys take the defaults).

        Raises:
            ValueError: an unknown key (named, with the valid ones) or a value of the wrong
                type (named, with the type it needs).
        """
        check_fields(d)
        fields = {f.name: f for f in dataclasses.fields(cls)}
        return cls(**{k: coerce(k, v, field_default(fields[k])) for k, v in d.items()})

    def validate(self) -> TrainConfig:
        """Check every value; raise ValueError naming the field and the fix. Returns self.

        Each group of :data:`GROUPS` checks its own fields, in that order, then the checks
        across groups run (a config with several errors names the first one found).
        """
        for group in GROUPS:
            group.validate(self)
        self._validate_across_groups()
        return self

    def _validate_across_groups(self) -> None:
        """What --env-id rules out of the evaluation, what --start-priority needs, and that
        some stop is set."""
        if self.env_id:
            for name, why in (
                ("eval_starts", "drives from start points along an mjdrive track"),
                ("video_every", "renders the mjdrive track"),
            ):
                if getattr(self, name):
                    self._bad(name, f"must be 0 with --env-id {self.env_id}: it {why}")
        if self.start_priority > 0:
            if self.env_id:
                self._bad(
                    "start_priority",
                    f"must be 0 with --env-id {self.env_id}: it moves the start draws of the "
                    "mjdrive task's dynamic start (drop --env-id and give --start dynamic)",
                )
            if self.track == PROCGEN_TRACK:
                self._bad(
                    "start_priority",
                    "moves the start draws of one track, and --track procgen drives many: "
                    "drop --start-priority (or train on a shipped track)",
                )
            if self.start != "dynamic":
                self._bad(
                    "start_priority",
                    f"moves dynamic start draws, and --start {self.start} draws none: give "
                    "--start dynamic (or drop --start-priority)",
                )
            if not self.eval_every:
                self._bad(
                    "start_priority",
                    "starts before the places where greedy evaluations failed, and "
                    "--eval-every 0 runs none: give --eval-every N > 0",
                )
        if self.eval_test_tracks and (self.env_id or self.track != PROCGEN_TRACK):
            self._bad(
                "eval_test_tracks",
                "needs --track procgen (and no --env-id): test tracks are generated tracks",
            )
        if (
            self.max_episodes == 0
            and self.max_env_steps == 0
            and self.max_wall_time == 0
            and self.fine_tune_episodes < 0
        ):
            self._bad(
                "max_episodes",
                "is 0 and no other stop (max_env_steps, max_wall_time, "
                "fine_tune_episodes) is set; the run would never end",
            )


#: What a run whose config.json lacks a field was trained with: the behaviour before that
#: option existed (every config.json holds every field of its day). A resume fills them in,
#: so that changed defaults never change a resumed run.
BEFORE_FIELD: dict[str, Any] = {
    "lr_decay_steps": 0,
    "lr_decay_start": 0,
    "lr_final": 0.0,
    "init_from": "",
    "loss": "huber",
    "n_step": 1,
    "reward_scale": 1.0,
    "eval_starts": 0,
    "eval_test_tracks": 0,
    "best_by": "fixed",
    "video_every": 0,
    "video_frame_skip": 2,
    "pin_learner": False,
}


def check_fields(d: dict) -> None:
    """Raise ValueError naming the keys of ``d`` that are no :class:`TrainConfig` field."""
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    unknown = sorted(set(d) - names)
    if unknown:
        raise ValueError(f"unknown config field(s) {unknown}; valid fields: {sorted(names)}")


def read_config_file(path: str) -> dict:
    """The fields of a JSON config file (a run's config.json, or any subset of fields).

    Raises:
        ValueError: the file is missing, not JSON, not an object, or names an unknown field.
    """
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except FileNotFoundError:
        raise ValueError(f"--config {path}: no such file") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"--config {path}: not a readable JSON file ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(
            f"--config {path}: must hold a JSON object of TrainConfig fields, "
            'e.g. {"lr": 0.0003, "n_step": 3}'
        )
    try:
        check_fields(data)
    except ValueError as exc:
        raise ValueError(f"--config {path}: {exc}") from None
    return data
