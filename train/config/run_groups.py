"""The groups of :class:`~mjdrive.train.config.TrainConfig` around the learner, each a
dataclass of the fields of one concern that checks its own values (:mod:`.fields`): the run
folder, the trainer loop and its machine, the environment, when a run stops, and the greedy
evaluations. The learner's groups are in :mod:`.learner_groups`.

A new group: a dataclass in one of the two group modules (a ``title``, its fields, a
``validate`` that calls ``self._check_declared(<Group>)``), then a base of ``TrainConfig`` and
an entry of ``GROUPS`` (train_config.py). Field names must stay unique across groups:
``cfg.<field>`` is flat.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import ClassVar

from mjdrive.train.config.fields import ConfigGroup, field_default, opt

from mjdrive import checks, procedural
from mjdrive.procedural_set import DEFAULT_NUM_TRACKS, TrackSet
from mjdrive.procgen_env import PROCGEN_TRACK, split_set_options
from mjdrive.track_validation import DEFAULT_WIDTH

__all__ = [
    "RunConfig",
    "LoopConfig",
    "EnvConfig",
    "StopConfig",
    "EvalConfig",
    "MJDRIVE_TASK_FIELDS",
]

START_CHOICES = ("fixed", "dynamic")
MODE_CHOICES = ("sync", "async")
ASYNC_LEARNER_CHOICES = ("process", "thread")
BEST_BY_CHOICES = ("fixed", "starts")
DEVICE_CHOICES_HINT = "'auto', 'cpu', 'cuda' or 'cuda:N'"


@dataclass
class RunConfig(ConfigGroup):
    """The run folder: its name, the seed, and what is written there (checkpoints, logs)."""

    title: ClassVar[str] = "run folder and checkpoints"

    name: str = opt(
        "",
        "Run name; the run folder is <runs_dir>/<name>. Empty: '<track>-<start>-s<seed>'.",
    )
    runs_dir: str = opt("runs", "Parent folder of run folders.")
    seed: int = opt(
        0,
        "Seed of python, numpy, torch and the environments (env i gets seed + i).",
        minimum=0,
    )
    checkpoint_every: int = opt(
        500,
        "Write checkpoint.pt once this many episodes have ended since the last one (and "
        "always at the end).",
        minimum=1,
    )
    checkpoint_every_seconds: float = opt(
        120.0,
        "Also write checkpoint.pt once this many seconds of wall time have passed since the "
        "last one (0: by episodes only); a hard kill (SIGKILL, the OOM killer, a lost node) "
        "then loses at most this much work: --resume drops what came after the checkpoint.",
    )
    save_buffer: bool = opt(
        True,
        "Store the replay buffer in checkpoint.pt (86 bytes per stored transition), so that a "
        "resumed run learns from the replay it had; --no-save-buffer: ~1 MB checkpoints, and "
        "a resumed run starts from an empty replay.",
    )
    tensorboard: bool = opt(True, "Write TensorBoard events under <run>/tb.")
    progress: bool = opt(True, "Show a tqdm progress bar.")

    def validate(self) -> None:
        """Types and counts, and a checkpoint period in seconds that is a number >= 0."""
        self._check_declared(RunConfig)
        if not (
            math.isfinite(self.checkpoint_every_seconds) and self.checkpoint_every_seconds >= 0
        ):
            self._bad(
                "checkpoint_every_seconds", "must be >= 0 seconds (0: by episodes only), e.g. 120"
            )


@dataclass
class LoopConfig(ConfigGroup):
    """Where and how the training loop runs: the device, threads, and sync or async
    (docs/TRAINING.md, "Sync and async")."""

    title: ClassVar[str] = "trainer loop and machine"

    device: str = opt(
        "auto",
        "Torch device: 'auto' (cuda if available, else cpu), 'cpu', 'cuda' or 'cuda:N'.",
    )
    torch_threads: int = opt(
        1,
        "torch.set_num_threads on CPU (0 leaves torch's default; why 1: docs/TRAINING.md, "
        '"Throughput"). With --mode async and a learner process it is the learner\'s (the '
        "actor uses 1).",
        minimum=0,
    )
    mode: str = opt(
        "sync",
        "'sync' (the reference: env steps and gradient updates alternate in one thread; a "
        "seed repeats a run exactly) or 'async' (actor-learner: the learner updates in its "
        "own process or thread while the actor steps the envs, at the same update-to-data "
        "ratio).",
        choices=MODE_CHOICES,
    )
    async_learner: str = opt(
        "process",
        "--mode async: run the learner in its own 'process' (torch.multiprocessing, replay in "
        "shared memory) or in a 'thread' of the trainer's process.",
        choices=ASYNC_LEARNER_CHOICES,
    )
    weight_sync_every: int = opt(
        10,
        "--mode async: the learner hands its Q-network weights to the actor every this many "
        "gradient updates (and when it has caught up and waited 5 ms for data: the actor "
        "paused).",
        minimum=1,
    )
    max_update_lag: int = opt(
        100,
        "--mode async: the actor waits while the learner is more than this many updates "
        "behind the train_freq / gradient_steps ratio, so the acting policy is at most "
        "max_update_lag + weight_sync_every updates old.",
        minimum=1,
    )
    pin_learner: bool = opt(
        True,
        "--mode async with a learner process, on 2 or more CPU cores (Linux): the learner "
        "runs on the last core this process may use, the actor and its env threads on the "
        'others (docs/TRAINING.md, "Throughput"). --no-pin-learner leaves the cores to the '
        "scheduler.",
    )

    def validate(self) -> None:
        """Types, choices and counts, and a device torch knows."""
        self._check_declared(LoopConfig)
        if not (self.device in ("auto", "cpu", "mps") or self.device.startswith("cuda")):
            self._bad("device", f"is unknown; use {DEVICE_CHOICES_HINT}")


@dataclass
class EnvConfig(ConfigGroup):
    """The environment: the mjdrive task (track, start, kwargs) or another Gymnasium env."""

    title: ClassVar[str] = "environment"

    env_id: str = opt(
        "",
        "Gymnasium env id to train on instead of the mjdrive task, e.g. 'CartPole-v1' (any "
        "env with a Discrete action space and a 1-D Box observation; built by gymnasium.make "
        "with --env-kwargs). Empty: the mjdrive task of --track, --start, --task-kwargs and "
        "--environment-kwargs (the paper's).",
    )
    env_kwargs: dict = opt(
        {},
        "--env-id: kwargs of gymnasium.make as JSON, e.g. '{\"max_episode_steps\": 200}'.",
    )
    track: str = opt(
        "paper",
        "Track: a shipped name ('paper', 'oval'), a path to a centerline CSV, or 'procgen': "
        "procedural tracks, one drawn per episode from the set that --task-kwargs chooses "
        "(num_tracks, difficulty, track_length, track_width, cache_size; split stays "
        '\'train\'), e.g. \'{"num_tracks": 10, "difficulty": "medium"}\'.',
    )
    start: str = opt(
        "fixed",
        "Training protocol: 'fixed' (task fixed_start) or 'dynamic' (task dynamic_start).",
        choices=START_CHOICES,
    )
    task_kwargs: dict = opt(
        {},
        'Task kwargs as JSON, passed through, e.g. \'{"start_period": 10, "lateral_jitter": '
        "0.5}'.",
    )
    environment_kwargs: dict = opt(
        {},
        "dm_control Environment kwargs as JSON (passed through to mjdrive.suite.load).",
    )
    num_envs: int = opt(
        4,
        "In-process environments stepped in lockstep (one batched forward pass for all).",
        minimum=1,
    )
    env_threads: int = opt(
        0,
        "Threads stepping the training envs (mjdrive.vector; the results do not depend on "
        "it). 0: one per CPU core.",
        minimum=0,
    )

    def validate(self) -> None:
        """Types and counts, a track, and no mjdrive-task option beside --env-id (it would be
        ignored) nor --env-kwargs without it."""
        self._check_declared(EnvConfig)
        if not self.track:
            self._bad(
                "track", "is empty; give a shipped track name ('paper', 'oval') or a CSV path"
            )
        if self.track == PROCGEN_TRACK and not self.env_id:
            self._check_track_set()
        if self.env_kwargs and not self.env_id:
            self._bad("env_kwargs", "needs --env-id (the mjdrive task takes --task-kwargs)")
        if self.env_id:
            for f in dataclasses.fields(EnvConfig):
                if f.name in MJDRIVE_TASK_FIELDS and getattr(self, f.name) != field_default(f):
                    flag = "--" + f.name.replace("_", "-")
                    self._bad(
                        f.name,
                        f"is an option of the mjdrive task, which --env-id {self.env_id} "
                        f"replaces: drop {flag} (or drop --env-id to train on the mjdrive task)",
                    )

    def _check_track_set(self) -> None:
        """``--track procgen``: the set's options in --task-kwargs, checked as the env will
        (pure numpy, no track generated), and the training split."""
        own, _ = split_set_options(self.task_kwargs)
        if own.get("split", "train") != "train":
            self._bad(
                "task_kwargs",
                "trains on the 'test' split: --track procgen trains on 'train' tracks and "
                "keeps 'test' for evaluation (--eval-test-tracks, the procgen study); drop split",
            )
        try:
            TrackSet(
                "train",
                own.get("num_tracks", DEFAULT_NUM_TRACKS),
                own.get("track_length", procedural.DEFAULT_LENGTH),
                own.get("track_width", DEFAULT_WIDTH),
                own.get("difficulty", procedural.DEFAULT_DIFFICULTY),
            )
            checks.integer("cache_size (track envs kept)", own.get("cache_size", 1), minimum=1)
        except (TypeError, ValueError) as exc:
            self._bad(
                "task_kwargs", f"does not choose a procgen track set (--track procgen): {exc}"
            )


#: The EnvConfig fields that build the mjdrive task, which ``--env-id`` replaces.
MJDRIVE_TASK_FIELDS = ("track", "start", "task_kwargs", "environment_kwargs")


@dataclass
class StopConfig(ConfigGroup):
    """When a run stops: episodes, env steps or wall time (and --fine-tune-episodes)."""

    title: ClassVar[str] = "stopping"

    max_episodes: int = opt(
        40_000,
        "Stop after this many training episodes (0: no limit).",
        minimum=0,
    )
    max_env_steps: int = opt(0, "Stop after this many env steps (0: no limit).", minimum=0)
    max_wall_time: float = opt(
        0.0,
        "Stop after this many seconds of wall time in this process (0: no limit).",
    )

    def validate(self) -> None:
        """Counts, and a wall time >= 0 (that some stop is set is a check across groups)."""
        self._check_declared(StopConfig)
        if not self.max_wall_time >= 0:
            self._bad("max_wall_time", "must be >= 0 seconds (0: no limit)")


@dataclass
class EvalConfig(ConfigGroup):
    """The greedy evaluations: how often, from which starts, what best.pt keeps, videos."""

    title: ClassVar[str] = "evaluation"

    eval_every: int = opt(
        50,
        "Greedy evaluation from the fixed start every this many episodes (0: never).",
        minimum=0,
    )
    eval_episodes: int = opt(
        1,
        "Greedy episodes per evaluation (the fixed start is deterministic). On --track "
        "procgen, episode i drives training track i % num_tracks from its fixed start.",
        minimum=1,
    )
    eval_starts: int = opt(
        0,
        "At each evaluation also drive greedily from this many start points drawn along the "
        "track, the same points every time (one fixed-start drive is a lottery over nearby "
        "weights); eval.csv gains starts_distance (mean, m) and starts_completed. 0: off.",
        minimum=0,
    )
    eval_test_tracks: int = opt(
        0,
        "--track procgen: at each evaluation also drive this many tracks of the 'test' split "
        "(never trained on) from their fixed starts, test track i always the same; eval.csv "
        "gains test_distance (mean, m) and test_completed. Reported only: best.pt is chosen "
        "on the training tracks. 0: off.",
        minimum=0,
    )
    best_by: str = opt(
        "fixed",
        "What best.pt keeps: 'fixed' (completed, then distance or lap time of the fixed-start "
        "drive; the paper's) or 'starts' (fixed-start completion first, then completions and "
        "mean distance over the fixed start and the --eval-starts points, then lap time; when "
        "every drive completed, lap time alone).",
        choices=BEST_BY_CHOICES,
    )
    video_every: int = opt(
        0,
        "Render one greedy fixed-start episode to <run>/videos/ every this many evaluations "
        "(0: off). Needs an OpenGL backend (MUJOCO_GL=egl or osmesa).",
        minimum=0,
    )
    video_frame_skip: int = opt(2, "Keep one video frame every this many control steps.", minimum=1)

    def validate(self) -> None:
        """Types, choices and counts; --best-by starts needs start points to evaluate."""
        self._check_declared(EvalConfig)
        if self.best_by == "starts" and not (self.eval_starts > 0 and self.eval_every > 0):
            self._bad("best_by", "'starts' needs --eval-starts N > 0 and --eval-every > 0")
