"""Study configs: which runs a study trains, and the trainer settings of every run.

A study config is a :class:`StudyConfig`: the study-only fields (tracks, protocols, seeds,
the generalisation caps) plus ``train``, a dict of :class:`~mjdrive.train.config.TrainConfig`
overrides under the trainer's own field names. Every run of the study is
``TrainConfig(**train, track=..., start=protocol, seed=..., name=..., runs_dir=...)``, written
to a JSON file that the trainer starts from (``mjdrive-train --config FILE``). The trainer's
defaults are the settings that drove the paper track, so a preset overrides only what a study
needs on top: its budget, its stop rules, the quick caps, or the paper's plain learner.
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field
from typing import Any

from mjdrive.train.config import TrainConfig, check_fields

from mjdrive.procgen_env import PROCGEN_TRACK

__all__ = [
    "PROTOCOLS",
    "PER_RUN_FIELDS",
    "PRESETS",
    "StudyConfig",
    "preset",
    "make_study",
    "run_name",
]

PROTOCOLS = ("fixed", "dynamic")
#: TrainConfig fields the study sets for each run (from tracks, protocols and seeds, and the
#: output folder); an override of one of them is refused, naming the study field to use.
PER_RUN_FIELDS = {
    "track": "--tracks",
    "start": "--protocols",
    "seed": "--seeds/--first-seed",
    "name": "(the run's name is <protocol>-s<seed>)",
    "runs_dir": "--out",
}

#: Trainer settings of every study run: no progress bar, one torch thread per run, and a
#: checkpoint (with the replay buffer) every 500 episodes or 5 minutes, whichever comes first:
#: a run whose worker dies resumes from it, and writing a full 1 M-transition buffer is a
#: small part of 5 minutes (the time is in docs/TRAINING.md).
_STUDY_TRAIN: dict[str, Any] = {
    "max_episodes": 0,
    "progress": False,
    "torch_threads": 1,
    "checkpoint_every": 500,
    "checkpoint_every_seconds": 300.0,
}
#: The paper's plain learner: 1-step eq. 1, Huber, constant lr 1e-4, eq. 9 over 40 000
#: episodes (the trainer's defaults before 0.2.0; docs/RESULTS.md measured it as "Huber").
_PLAIN_LEARNER: dict[str, Any] = {
    "loss": "huber",
    "n_step": 1,
    "lr": 1e-4,
    "lr_decay_steps": 0,
    "lr_decay_start": 0,
    "lr_final": 0.0,
    "target_update_interval": 2500,
    "exploration_episodes": 1000,
    "eps_k_max": 40_000,
    "eval_every": 100,
}

#: The named presets: study fields and ``train`` overrides. Everything a study runs with.
PRESETS: dict[str, dict[str, Any]] = {
    "paper": {
        "description": "the paper's study on the 6845 m paper track, as in docs/RESULTS.md: "
        "3 seeds per protocol, 60 min per run, stop 5000 episodes after the "
        "first traversal, generalisation with the task's own time limit",
        "tracks": ["paper"],
        "seeds": 3,
        "generalization_seconds": 0.0,
        "train": {**_STUDY_TRAIN, "max_wall_time": 3600.0, "fine_tune_episodes": 5000},
    },
    "reference": {
        "description": "the reference agent on the paper track (docs/RESULTS.md): 5 seeds per "
        "protocol, one run at a time with the whole machine (--jobs 1), the actor-learner, "
        "60 min per run, the evaluated policy an average of the weights (--policy-ema 3e-5), "
        "eq. 9's epsilon throughout (no 1 % phase after the first traversal: --fine-tune-eps "
        "-1), each evaluation also driving 8 starts along the track and best.pt the policy "
        "that completed most of them, then the fastest lap (--eval-starts 8 --best-by "
        "starts), final policy best.pt; generalisation of 20 jittered fixed starts and 20 "
        "unseen starts. Dynamic runs: every start along the track (no fixed-start fraction) "
        "and, from the first traversal on, a slower average (--fine-tune-policy-ema 1e-5). "
        "Fixed runs as the published 2026-12-18 study ran them",
        "tracks": ["paper"],
        "seeds": 5,
        "generalization_seconds": 0.0,
        "generalization_starts": 20,
        "generalization_jittered": 20,
        "train": {
            **_STUDY_TRAIN,
            "mode": "async",
            "max_wall_time": 3600.0,
            "fine_tune_episodes": 5000,
            "policy_ema": 3e-5,
            "fine_tune_eps": -1.0,
            "eval_starts": 8,
            "best_by": "starts",
        },
        "protocol_train": {
            "fixed": {"task_kwargs": {"fixed_start_fraction": 0.1}},
            "dynamic": {
                "task_kwargs": {"fixed_start_fraction": 0.0},
                "fine_tune_policy_ema": 1e-5,
            },
        },
    },
    "paper-plain": {
        "description": "the paper study with the paper's plain learner (Huber, 1-step, "
        "lr 1e-4, eq. 9 over 40 000 episodes); no such run completed the "
        "paper track",
        "tracks": ["paper"],
        "seeds": 3,
        "generalization_seconds": 0.0,
        "train": {
            **_STUDY_TRAIN,
            "max_wall_time": 3600.0,
            "fine_tune_episodes": 5000,
            **_PLAIN_LEARNER,
        },
    },
    "technical": {
        "description": "the 1172 m technical track: 4 seeds per protocol, 20 min per run "
        "(docs/RESULTS.md ran it with loss huber)",
        "tracks": ["technical"],
        "seeds": 4,
        "generalization_seconds": 600.0,
        "train": {**_STUDY_TRAIN, "max_wall_time": 1200.0, "fine_tune_episodes": 5000},
    },
    "procgen": {
        "description": "generalisation across generated tracks (issue #37): DQN with the "
        "dynamic start trained on 1, 10 and 100 procedural training tracks (difficulty 0.5, "
        "1.5 km), 3 seeds each, 1 000 000 env steps per run (sync); each run's best.pt "
        "(chosen on 3 of its training tracks) driven from the fixed start of 20 unseen test "
        "tracks, of up to 20 of its training tracks and of the shipped paper track",
        "tracks": ["procgen"],
        "protocols": ["dynamic"],
        "seeds": 3,
        "track_counts": [1, 10, 100],
        "test_tracks": 20,
        "train": {**_STUDY_TRAIN, "max_env_steps": 1_000_000, "eval_every": 100},
    },
    "quick": {
        "description": "a check of the whole pipeline in a few minutes: the oval, 2 seeds, "
        "1 min per run, tiny schedule and generalisation caps",
        "tracks": ["oval"],
        "seeds": 2,
        "generalization_seconds": 30.0,
        "generalization_starts": 2,
        "generalization_randomized": 1,
        "train": {
            **_STUDY_TRAIN,
            "max_wall_time": 60.0,
            "eps_k_max": 300,
            "exploration_episodes": 20,
            "fine_tune_episodes": 50,
            "eval_every": 10,
            "lr_decay_steps": 0,
        },
    },
}


def run_name(protocol: str, seed: int) -> str:
    """The run folder's name of one (protocol, seed)."""
    return f"{protocol}-s{seed}"


@dataclass
class StudyConfig:
    """One study: tracks x protocols x seeds runs, each with the same trainer overrides."""

    tracks: tuple[str, ...] = ("paper",)
    """Tracks to train on (shipped names or centerline CSVs); one report per track."""
    protocols: tuple[str, ...] = PROTOCOLS
    """Training protocols: 'fixed' and/or 'dynamic'."""
    seeds: int = 3
    """Seeds per protocol and track."""
    first_seed: int = 0
    """Train seeds first_seed .. first_seed + seeds - 1."""
    generalization: bool = True
    """Evaluate every run's best.pt on unseen starts, held-out tracks and randomisation."""
    generalization_seconds: float = 600.0
    """Sim-time cap of each generalisation episode, s (0: the task's own limit)."""
    generalization_starts: int = 10
    """Unseen start points per generalisation."""
    generalization_randomized: int = 3
    """Domain-randomised episodes per generalisation."""
    generalization_jittered: int = 0
    """Drives from the jittered fixed start (+/- 0.5 m, +/- 0.15 rad) per generalisation."""
    train: dict[str, Any] = field(default_factory=dict)
    """TrainConfig overrides (the trainer's field names) for every run."""
    protocol_train: dict[str, dict[str, Any]] = field(default_factory=dict)
    """TrainConfig overrides of one protocol's runs, on top of ``train`` (e.g. a longer
    budget for the fixed start); an option given on the command line applies to every run."""
    track_counts: tuple[int, ...] = ()
    """With tracks ['procgen']: one cell per count, its runs trained on that many generated
    training tracks (docs/REPRODUCE.md, *The procgen study*)."""
    test_tracks: int = 20
    """With tracks ['procgen']: unseen test tracks each final policy drives."""
    preset: str = ""
    """The preset this config started from ('' for none)."""

    def validate(self) -> StudyConfig:
        """Check the study fields and the overrides (with the trainer's own errors).

        Raises:
            ValueError: naming the field and the fix.
        """
        if not self.tracks or not all(isinstance(t, str) and t for t in self.tracks):
            raise ValueError(
                f"study field 'tracks'={list(self.tracks)!r} must name one or "
                "more tracks, e.g. --tracks paper technical"
            )
        from mjdrive.assets import track_names

        shipped = track_names()
        self._check_procgen()
        for t in self.tracks:
            if t == PROCGEN_TRACK:
                continue
            if t not in shipped and not os.path.isfile(t):
                raise ValueError(
                    f"study field 'tracks': {t!r} is neither a shipped track "
                    f"{shipped} nor a centerline CSV file"
                )
        bad = [p for p in self.protocols if p not in PROTOCOLS]
        if not self.protocols or bad:
            raise ValueError(
                f"study field 'protocols'={list(self.protocols)!r}: use one or "
                f"both of {list(PROTOCOLS)}"
            )
        for name, low in (
            ("seeds", 1),
            ("first_seed", 0),
            ("generalization_starts", 0),
            ("generalization_randomized", 0),
            ("generalization_jittered", 0),
        ):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < low:
                raise ValueError(f"study field '{name}'={v!r} must be an integer >= {low}")
        if not self.generalization_seconds >= 0:
            raise ValueError(
                f"study field 'generalization_seconds'="
                f"{self.generalization_seconds!r} must be >= 0 (0: the task's "
                "own limit)"
            )
        bad = sorted(set(self.protocol_train) - set(PROTOCOLS))
        if bad:
            raise ValueError(
                f"study field 'protocol_train' has unknown protocol(s) {bad}; use {list(PROTOCOLS)}"
            )
        for overrides in (self.train, *self.protocol_train.values()):
            check_fields(overrides)
            fixed = sorted(set(overrides) & set(PER_RUN_FIELDS))
            if fixed:
                raise ValueError(
                    f"trainer field(s) {fixed} are set per run by the study; use "
                    + ", ".join(f"{PER_RUN_FIELDS[k]} for {k}" for k in fixed)
                )
        for track in self.tracks:
            for protocol in self.protocols:
                for count in self.track_counts if track == PROCGEN_TRACK else (None,):
                    self.run_config(track, protocol, self.first_seed, "runs", count)  # validates
        return self

    def _check_procgen(self) -> None:
        """``track_counts`` and ``test_tracks`` go with ``tracks ['procgen']`` alone."""
        if PROCGEN_TRACK not in self.tracks:
            if self.track_counts:
                raise ValueError(
                    "study field 'track_counts' needs tracks ['procgen'] (--tracks procgen)"
                )
            return
        if list(self.tracks) != [PROCGEN_TRACK]:
            raise ValueError(
                f"study field 'tracks'={list(self.tracks)!r}: a procgen study trains on "
                "generated tracks only; run the shipped tracks as a study of their own"
            )
        counts = list(self.track_counts)
        if not counts or not all(
            isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in counts
        ):
            raise ValueError(
                f"study field 'track_counts'={counts!r} must be one or more numbers of "
                "training tracks >= 1, e.g. [1, 10, 100]"
            )
        if isinstance(self.test_tracks, bool) or not isinstance(self.test_tracks, int):
            raise ValueError(f"study field 'test_tracks'={self.test_tracks!r} must be an int >= 1")
        if self.test_tracks < 1:
            raise ValueError(f"study field 'test_tracks'={self.test_tracks!r} must be >= 1")

    def run_config(
        self, track: str, protocol: str, seed: int, runs_dir: str, num_tracks: int | None = None
    ) -> TrainConfig:
        """The validated TrainConfig of one run of this study; on ``track`` ``"procgen"``,
        of the cell of ``num_tracks`` training tracks (each built once per car, best.pt
        chosen on up to 3 of them unless the study sets ``eval_episodes``)."""
        fields = {
            **self.train,
            **self.protocol_train.get(protocol, {}),
            "track": track,
            "start": protocol,
            "seed": seed,
            "name": run_name(protocol, seed),
            "runs_dir": str(runs_dir),
        }
        if track == PROCGEN_TRACK and num_tracks is not None:
            given = fields.get("task_kwargs", {})
            fields["task_kwargs"] = {"cache_size": num_tracks, **given, "num_tracks": num_tracks}
            fields.setdefault("eval_episodes", min(num_tracks, 3))
        return TrainConfig.from_dict(fields).validate()

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        return json.loads(json.dumps(dataclasses.asdict(self)))


def preset(name: str, **overrides: Any) -> StudyConfig:
    """The study config of a named preset, with study fields and ``train`` overrides on top.

    Args:
        name: a key of :data:`PRESETS`.
        **overrides: study fields; ``train`` is merged into the preset's trainer overrides.

    Returns:
        The validated :class:`StudyConfig`.

    Raises:
        ValueError: an unknown preset or field, or a bad value (the trainer's own message
            for a trainer field).
    """
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    base = {k: v for k, v in PRESETS[name].items() if k != "description"}
    return make_study({**base, "preset": name}, **overrides)


def make_study(base: dict, **overrides: Any) -> StudyConfig:
    """A study config from a dict of its fields (a preset, or a recorded study's
    :meth:`StudyConfig.to_dict`), with study fields and ``train`` overrides on top.

    Raises:
        ValueError: as :func:`preset`.
    """
    base = dict(base)
    given = overrides.pop("train", {})
    train = {**base.pop("train", {}), **given}
    # an option given for the whole study wins over a protocol's own value
    per_protocol = base.pop("protocol_train", {})
    per_protocol = overrides.pop("protocol_train", per_protocol)
    if not isinstance(per_protocol, dict) or not all(
        isinstance(d, dict) for d in per_protocol.values()
    ):
        raise ValueError(
            f"study field 'protocol_train'={per_protocol!r} must map a protocol to its "
            'trainer overrides, e.g. {"fixed": {"max_wall_time": 3600}}'
        )
    protocol_train = {
        p: {k: v for k, v in d.items() if k not in given} for p, d in per_protocol.items()
    }
    fields = {f.name for f in dataclasses.fields(StudyConfig)}
    unknown = sorted((set(base) | set(overrides)) - fields)
    if unknown:
        raise ValueError(f"unknown study field(s) {unknown}; valid: {sorted(fields)}")
    values = {**base, **overrides}
    for key in ("tracks", "protocols", "track_counts"):
        if key in values:
            values[key] = tuple(dict.fromkeys(values[key]))
    return StudyConfig(
        **values, train=train, protocol_train={p: d for p, d in protocol_train.items() if d}
    ).validate()
