"""The training configuration: one dataclass, a docstring per field, an argparse CLI from it.

The CLI is generated from the dataclass: every field becomes ``--field-name`` (underscores to
dashes), its help text is the field's docstring (read from this file's source), booleans take
``--flag`` / ``--no-flag``, tuples take several values, dicts take a JSON object.

Why one module of ~650 lines: the dataclass *is* the vocabulary (CLI flags, config.json keys,
study overrides), and each of its ~60 fields carries its docstring and its check; splitting
the fields would split the one list a user reads. (Issue #33 asks for fields grouped into
sections that validate themselves; until then the checks are grouped by concern in
``TrainConfig._validate_*``.)
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import json
import math
import os
import textwrap
from dataclasses import dataclass, field
from typing import Any

__all__ = [
    "TrainConfig",
    "field_docs",
    "build_parser",
    "add_field_options",
    "parse_args",
    "read_config_file",
    "check_fields",
    "BEFORE_FIELD",
]

START_CHOICES = ("fixed", "dynamic")
LOSS_CHOICES = ("huber", "mse")
MODE_CHOICES = ("sync", "async")
ASYNC_LEARNER_CHOICES = ("process", "thread")
BEST_BY_CHOICES = ("fixed", "starts")
DEVICE_CHOICES_HINT = "'auto', 'cpu', 'cuda' or 'cuda:N'"


@dataclass
class TrainConfig:
    """Everything a training run depends on; saved as ``runs/<name>/config.json``.

    The defaults are the settings that drove the paper track (docs/RESULTS.md: MSE loss,
    3-step returns, lr 3e-4 decayed to 3e-5, eq. 9 over 3000 episodes); the paper's plain
    learner (Huber, 1-step, lr 1e-4, eq. 9 over 40 000 episodes) is the study preset
    ``paper-plain`` (:data:`mjdrive.train.study.presets.PRESETS`).
    """

    # --- run -----------------------------------------------------------------------------
    name: str = ""
    """Run name; the run folder is <runs_dir>/<name>. Empty: '<track>-<start>-s<seed>'."""
    runs_dir: str = "runs"
    """Parent folder of run folders."""
    seed: int = 0
    """Seed of python, numpy, torch and the environments (env i gets seed + i)."""
    device: str = "auto"
    """Torch device: 'auto' (cuda if available, else cpu), 'cpu', 'cuda' or 'cuda:N'."""
    torch_threads: int = 1
    """torch.set_num_threads on CPU (0 leaves torch's default). 1 measured fastest on 2 cores.
    With --mode async and a learner process it is the learner's (the actor uses 1)."""

    # --- trainer mode (docs/TRAINING.md, "Sync and async") --------------------------------
    mode: str = "sync"
    """'sync' (the reference: env steps and gradient updates alternate in one thread; a seed
    repeats a run exactly) or 'async' (actor-learner: the learner updates in its own process
    or thread while the actor steps the envs, at the same update-to-data ratio)."""
    async_learner: str = "process"
    """--mode async: run the learner in its own 'process' (torch.multiprocessing, replay in
    shared memory) or in a 'thread' of the trainer's process."""
    weight_sync_every: int = 10
    """--mode async: the learner hands its Q-network weights to the actor every this many
    gradient updates (and when it has caught up and waited 5 ms for data: the actor paused)."""
    max_update_lag: int = 100
    """--mode async: the actor waits while the learner is more than this many updates behind
    the train_freq / gradient_steps ratio, so the acting policy is at most max_update_lag +
    weight_sync_every updates old."""
    pin_learner: bool = True
    """--mode async with a learner process, on 2 or more CPU cores (Linux): the learner runs on
    the last core this process may use, the actor and its env threads on the others
    (docs/TRAINING.md, "Throughput"). --no-pin-learner leaves the cores to the scheduler."""

    # --- environment ---------------------------------------------------------------------
    env_id: str = ""
    """Gymnasium env id to train on instead of the mjdrive task, e.g. 'CartPole-v1' (any env
    with a Discrete action space and a 1-D Box observation; built by gymnasium.make with
    --env-kwargs). Empty: the mjdrive task of --track, --start, --task-kwargs and
    --environment-kwargs (the paper's)."""
    env_kwargs: dict = field(default_factory=dict)
    """--env-id: kwargs of gymnasium.make as JSON, e.g. '{"max_episode_steps": 200}'."""
    track: str = "paper"
    """Track: a shipped name ('paper', 'oval') or a path to a centerline CSV."""
    start: str = "fixed"
    """Training protocol: 'fixed' (task fixed_start) or 'dynamic' (task dynamic_start)."""
    task_kwargs: dict = field(default_factory=dict)
    """Task kwargs as JSON, passed through, e.g. '{"start_period": 10, "lateral_jitter": 0.5}'."""
    environment_kwargs: dict = field(default_factory=dict)
    """dm_control Environment kwargs as JSON (passed through to mjdrive.suite.load)."""
    num_envs: int = 4
    """In-process environments stepped in lockstep (one batched forward pass for all)."""
    env_threads: int = 0
    """Threads stepping the training envs (mjdrive.vector; the results do not depend on it).
    0: one per CPU core."""

    # --- network and learner -------------------------------------------------------------
    hidden: tuple[int, ...] = (256, 256)
    """Hidden layer widths of the Q-network MLP."""
    lr: float = 3e-4
    """Adam learning rate (the start of the decay when lr_decay_steps > 0)."""
    lr_decay_steps: int = 650_000
    """Decay the learning rate linearly over this many env steps (0: constant lr)."""
    lr_decay_start: int = 650_000
    """Env step at which the linear lr decay begins."""
    lr_final: float = 3e-5
    """Learning rate at the end of the decay (and after it)."""
    fine_tune_lr: float = 0.0
    """Learning rate from the first full traversal in a greedy eval on (the fine-tuning phase),
    where it is lower than the decay's; 0: the decay's throughout."""
    init_from: str = ""
    """Start a fresh run from the Q-network weights of this best.pt or checkpoint.pt
    (fine-tuning a trained policy); optimizer, replay buffer and counters start fresh.
    A resumed run continues from its own checkpoint and ignores this."""
    gamma: float = 0.99
    """Discount factor of eq. 1."""
    batch_size: int = 128
    """Minibatch size of each gradient step."""
    buffer_size: int = 1_000_000
    """Replay buffer capacity in transitions (86 bytes each for the 10-float state)."""
    learning_starts: int = 5_000
    """Env steps collected before the first gradient step."""
    train_freq: int = 4
    """Do `gradient_steps` updates every `train_freq` env steps (summed over all envs)."""
    gradient_steps: int = 1
    """Gradient steps per training round."""
    target_update_interval: int = 1_000
    """Gradient updates between target syncs (hard copy when tau = 1)."""
    tau: float = 1.0
    """Target sync rate: 1 = hard copy; 0 < tau < 1 = Polyak average at each sync."""
    flush_denormal: bool = True
    """Flush denormal floats to zero during each gradient step (the CPU's FTZ/DAZ modes):
    Adam's second moments of dead ReLU units decay into the denormal range, where x86
    arithmetic is many times slower (benchmarks/train_speed.py measures the update; the
    figures are in docs/TRAINING.md, "Throughput"). Values below 1.2e-38 become 0; the env and
    the actor are not affected. --no-flush-denormal: IEEE denormals."""
    policy_ema: float = 0.0
    """Evaluate, keep (best.pt) and ship an exponential moving average of the online
    Q-network's weights, moved toward them by this rate after every gradient step (a horizon
    of about 1/rate updates), instead of the online network itself; the actor still explores
    with the online network. Averaging smooths the policy churn of DQN, where a greedy policy
    that drove a full lap loses it within the next 50 episodes. 0: off."""
    double_dqn: bool = True
    """Double DQN target (online argmax, target evaluation); --no-double-dqn = plain DQN."""
    max_grad_norm: float = 10.0
    """Clip the gradient to this global L2 norm (0 disables)."""
    loss: str = "mse"
    """TD loss: 'mse' or 'huber' (smooth L1, delta 1, as in DQN and SB3). With the paper's
    +-100 rewards a crash's TD error is ~100, where Huber's gradient is capped at 1 and mse's
    is not; only mse runs completed the paper track."""
    n_step: int = 3
    """Bootstrap after this many env steps (n-step return, Rainbow); 1 = the paper's eq. 1."""
    reward_scale: float = 1.0
    """Rewards are multiplied by this before they enter the replay buffer (the learner's
    units only; metrics stay in the env's units)."""

    # --- exploration (eq. 9) -------------------------------------------------------------
    eps_unit: str = "episode"
    """What drives eq. 9: 'episode' (paper) or 'step' (then the counts below are env steps)."""
    exploration_episodes: int = 100
    """eps = 1 for episodes 1..exploration_episodes (eq. 9; the paper's 1000)."""
    eps_k_max: int = 3_000
    """k_max of eq. 9: eps reaches eps_min at the latest at this episode (the paper's 40 000)."""
    eps_power: float = 2.0
    """Power-law exponent p of eq. 9."""
    eps_start: float = 0.95
    """eps at the first decay episode (the paper's 95 %)."""
    eps_min: float = 0.05
    """Floor of eps during the decay (the paper's 5 %)."""
    fine_tune_eps: float = 0.01
    """Fixed eps after the first full traversal in a greedy eval (paper 1 %); <0 disables."""
    fine_tune_episodes: int = -1
    """Stop this many episodes after the first full traversal (-1: do not stop on this)."""

    # --- stopping, evaluation, saving ----------------------------------------------------
    max_episodes: int = 40_000
    """Stop after this many training episodes (0: no limit)."""
    max_env_steps: int = 0
    """Stop after this many env steps (0: no limit)."""
    max_wall_time: float = 0.0
    """Stop after this many seconds of wall time in this process (0: no limit)."""
    eval_every: int = 50
    """Greedy evaluation from the fixed start every this many episodes (0: never)."""
    eval_episodes: int = 1
    """Greedy episodes per evaluation (the fixed start is deterministic)."""
    eval_starts: int = 0
    """At each evaluation also drive greedily from this many start points drawn along the
    track, the same points every time (one fixed-start drive is a lottery over nearby
    weights); eval.csv gains starts_distance (mean, m) and starts_completed. 0: off."""
    best_by: str = "fixed"
    """What best.pt keeps: 'fixed' (completed, then distance or lap time of the fixed-start
    drive; the paper's) or 'starts' (fixed-start completion first, then completions and mean
    distance over the fixed start and the --eval-starts points, then lap time; when every
    drive completed, lap time alone)."""
    video_every: int = 0
    """Render one greedy fixed-start episode to <run>/videos/ every this many evaluations
    (0: off). Needs an OpenGL backend (MUJOCO_GL=egl or osmesa)."""
    video_frame_skip: int = 2
    """Keep one video frame every this many control steps."""
    checkpoint_every: int = 500
    """Write checkpoint.pt once this many episodes have ended since the last one (and always
    at the end)."""
    checkpoint_every_seconds: float = 120.0
    """Also write checkpoint.pt once this many seconds of wall time have passed since the last
    one (0: by episodes only); a hard kill (SIGKILL, the OOM killer, a lost node) then loses at
    most this much work: --resume drops what came after the checkpoint."""
    save_buffer: bool = True
    """Store the replay buffer in checkpoint.pt (86 bytes per stored transition), so that a
    resumed run learns from the replay it had; --no-save-buffer: ~1 MB checkpoints, and a
    resumed run starts from an empty replay."""
    tensorboard: bool = True
    """Write TensorBoard events under <run>/tb."""
    progress: bool = True
    """Show a tqdm progress bar."""

    # --- speed switches (train/agent/fast_paths.py; docs/TRAINING.md, "Speed switches") ----
    # Each replaces one stock torch call of the reference update; all off (with
    # --no-flush-denormal and --no-pin-learner) is the stock update. Defaults: what the
    # trainer did before the switches existed.
    fused_adam: bool = True
    """Adam's fused kernel (torch.optim.Adam(fused=True)); the update's bits differ from the
    stock (foreach) Adam in the last place. --no-fused-adam: the stock Adam."""
    fast_clip: bool = True
    """Set the grads to None and clip their norm on a parameter list looked up once, bit for
    bit what optimizer.zero_grad(set_to_none=True) and torch.nn.utils.clip_grad_norm_ do.
    --no-fast-clip: the stock calls."""
    layer_cache: bool = True
    """Run the Q-networks' forward as F.linear / relu_ on their parameters looked up once,
    bit for bit the nn.Sequential forward. --no-layer-cache: the module calls."""
    compile_update: bool = False
    """torch.compile the TD loss (forward and backward; needs a C++ compiler on the CPU and
    costs tens of seconds at the start of each process); the bits may differ from eager."""
    numpy_actor: bool = True
    """--mode async: the actor picks its greedy actions by numpy on views of its CPU weights
    instead of a torch forward (a near-tie may pick another action). --mode sync always uses
    the torch forward, so that a seed repeats a run."""

    # ------------------------------------------------------------------------------------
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
        """JSON-ready dict (tuples become lists)."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        """Inverse of :meth:`to_dict` (missing keys take the defaults).

        Raises:
            ValueError: an unknown key (named, with the valid ones) or a value of the wrong
                type (named, with the type it needs).
        """
        check_fields(d)
        defaults = cls()
        return cls(**{k: _coerce(k, v, getattr(defaults, k)) for k, v in d.items()})

    def validate(self) -> TrainConfig:
        """Check every value; raise ValueError naming the field and the fix. Returns self.

        The checks run in groups, in this order (a config with several errors names the
        first one found): the choices, the environment, the integer counts, the learner,
        exploration, then stopping and saving.
        """
        self._validate_choices()
        self._validate_env()
        self._validate_counts()
        self._validate_learner()
        self._validate_exploration()
        self._validate_stopping()
        self._validate_speed_switches()
        return self

    def _bad(self, name: str, why: str) -> None:
        """Raise the ValueError of field ``name``: its value and ``why`` (with the fix)."""
        raise ValueError(f"config field '{name}'={getattr(self, name)!r} {why}")

    def _validate_choices(self) -> None:
        """The fields that take one of a few names (and the device)."""
        if self.start not in START_CHOICES:
            self._bad(
                "start", f"is unknown; use one of {list(START_CHOICES)} (--start fixed|dynamic)"
            )
        if self.mode not in MODE_CHOICES:
            self._bad("mode", f"is unknown; use one of {list(MODE_CHOICES)} (--mode sync|async)")
        if self.async_learner not in ASYNC_LEARNER_CHOICES:
            self._bad("async_learner", f"is unknown; use one of {list(ASYNC_LEARNER_CHOICES)}")
        if self.loss not in LOSS_CHOICES:
            self._bad("loss", f"is unknown; use one of {list(LOSS_CHOICES)} (--loss huber|mse)")
        if self.best_by not in BEST_BY_CHOICES:
            self._bad("best_by", f"is unknown; use one of {list(BEST_BY_CHOICES)}")
        if self.best_by == "starts" and not (self.eval_starts > 0 and self.eval_every > 0):
            self._bad("best_by", "'starts' needs --eval-starts N > 0 and --eval-every > 0")
        if self.eps_unit not in ("episode", "step"):
            self._bad("eps_unit", "is unknown; use 'episode' or 'step'")
        if not (
            self.device == "auto"
            or self.device == "cpu"
            or self.device.startswith("cuda")
            or self.device == "mps"
        ):
            self._bad("device", f"is unknown; use {DEVICE_CHOICES_HINT}")

    def _validate_env(self) -> None:
        """The track and the kwargs passed through to the env; what --env-id rules out."""
        if not self.track:
            self._bad(
                "track", "is empty; give a shipped track name ('paper', 'oval') or a CSV path"
            )
        for name in ("task_kwargs", "environment_kwargs", "env_kwargs"):
            if not isinstance(getattr(self, name), dict):
                self._bad(name, "must be a JSON object (dict), e.g. '{}'")
        if self.env_kwargs and not self.env_id:
            self._bad("env_kwargs", "needs --env-id (the mjdrive task takes --task-kwargs)")
        if self.env_id:
            for name, why in (
                ("eval_starts", "drives from start points along an mjdrive track"),
                ("video_every", "renders the mjdrive track"),
            ):
                if getattr(self, name):
                    self._bad(name, f"must be 0 with --env-id {self.env_id}: it {why}")

    def _validate_counts(self) -> None:
        """The integer counts: those that must be positive, those that may be 0."""
        positive = [
            "num_envs",
            "batch_size",
            "buffer_size",
            "train_freq",
            "gradient_steps",
            "target_update_interval",
            "eval_episodes",
            "checkpoint_every",
            "video_frame_skip",
            "n_step",
            "weight_sync_every",
            "max_update_lag",
        ]
        for name in positive:
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v <= 0:
                self._bad(name, "must be a positive integer")
        nonneg = [
            "exploration_episodes",
            "learning_starts",
            "max_episodes",
            "max_env_steps",
            "eval_every",
            "seed",
            "torch_threads",
            "video_every",
            "lr_decay_steps",
            "lr_decay_start",
            "eval_starts",
            "env_threads",
        ]
        for name in nonneg:
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                self._bad(name, "must be an integer >= 0")

    def _validate_learner(self) -> None:
        """The network, the learning rates and the other learner factors."""
        if not self.hidden or any(int(h) <= 0 for h in self.hidden):
            self._bad("hidden", "must be one or more positive layer widths, e.g. --hidden 256 256")
        if not (math.isfinite(self.lr) and self.lr > 0):
            self._bad("lr", "must be a positive learning rate, e.g. 1e-4")
        if self.lr_decay_steps > 0 and not (
            math.isfinite(self.lr_final) and 0 <= self.lr_final <= self.lr
        ):
            self._bad("lr_final", f"must be in [0, lr={self.lr}] for a decay, e.g. --lr-final 3e-5")
        if not (math.isfinite(self.reward_scale) and self.reward_scale > 0):
            self._bad("reward_scale", "must be a positive factor, e.g. 0.01 (1 = unscaled)")
        if not (0.0 <= self.gamma <= 1.0):
            self._bad("gamma", "must be in [0, 1], e.g. 0.99")
        if not (0.0 < self.tau <= 1.0):
            self._bad("tau", "must be in (0, 1]; 1 = hard target copy, e.g. 0.005 for Polyak")
        if not (math.isfinite(self.fine_tune_lr) and 0.0 <= self.fine_tune_lr):
            self._bad("fine_tune_lr", "must be >= 0 (0: the lr schedule's throughout), e.g. 3e-5")
        if not (math.isfinite(self.policy_ema) and 0.0 <= self.policy_ema < 1.0):
            self._bad(
                "policy_ema", "must be in [0, 1): 0 = off, e.g. 5e-5 for a ~20k-update average"
            )
        if not (math.isfinite(self.max_grad_norm) and self.max_grad_norm >= 0):
            self._bad("max_grad_norm", "must be >= 0 (0 disables clipping)")

    def _validate_exploration(self) -> None:
        """Eq. 9's epsilon schedule and the fine-tuning phase."""
        for name in ("eps_start", "eps_min"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                self._bad(name, "must be a probability in [0, 1]")
        if self.eps_min > self.eps_start:
            self._bad("eps_min", f"must be <= eps_start={self.eps_start}")
        if self.fine_tune_eps > 1.0:
            self._bad(
                "fine_tune_eps", "must be <= 1 (a probability), or < 0 to disable fine-tuning"
            )
        if self.eps_power <= 0:
            self._bad("eps_power", "must be > 0 (the exponent p of eq. 9), e.g. 2")
        if self.eps_k_max <= self.exploration_episodes:
            self._bad("eps_k_max", f"must be > exploration_episodes={self.exploration_episodes}")
        if self.fine_tune_episodes < -1:
            self._bad("fine_tune_episodes", "must be -1 (off) or >= 0")

    def _validate_speed_switches(self) -> None:
        """The speed switches are booleans; compile_update needs torch.compile to work here."""
        for name in ("fused_adam", "fast_clip", "layer_cache", "compile_update", "numpy_actor"):
            if not isinstance(getattr(self, name), bool):
                self._bad(name, f"must be true or false (--{name.replace('_', '-')} or "
                          f"--no-{name.replace('_', '-')})")  # fmt: skip
        if self.compile_update:
            from mjdrive.train.agent.fast_paths import compile_unavailable

            why = compile_unavailable(self.device)
            if why:
                self._bad("compile_update", f"cannot run here: {why}")

    def _validate_stopping(self) -> None:
        """Stops, checkpoints and the replay size: a run must end and its batches must fit."""
        if self.max_wall_time < 0:
            self._bad("max_wall_time", "must be >= 0 seconds (0: no limit)")
        if not (
            math.isfinite(self.checkpoint_every_seconds) and self.checkpoint_every_seconds >= 0
        ):
            self._bad(
                "checkpoint_every_seconds", "must be >= 0 seconds (0: by episodes only), e.g. 120"
            )
        if self.batch_size > self.buffer_size:
            self._bad(
                "batch_size",
                f"must be <= buffer_size={self.buffer_size}; lower --batch-size "
                "or raise --buffer-size",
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


def _coerce(name: str, value: Any, default: Any) -> Any:
    """``value`` (e.g. from JSON) as the type of the field's default, or a clear ValueError."""

    def bad(kind: str) -> ValueError:
        return ValueError(f"config field '{name}'={value!r} must be {kind}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        ):
            raise bad("a list of integers, e.g. [256, 256]")
        return tuple(value)
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise bad("a JSON object, e.g. {}")
        return value
    return value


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


# --- docstrings of fields, from the source -------------------------------------------------
def field_docs(cls: type = TrainConfig) -> dict[str, str]:
    """``{field: docstring}`` read from the attribute docstrings in the class source."""
    try:
        src = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    body = ast.parse(src).body[0].body  # type: ignore[attr-defined]
    docs: dict[str, str] = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (
            isinstance(node, ast.AnnAssign)
            and isinstance(node.target, ast.Name)
            and isinstance(nxt, ast.Expr)
            and isinstance(nxt.value, ast.Constant)
            and isinstance(nxt.value.value, str)
        ):
            docs[node.target.id] = " ".join(nxt.value.value.split())
    return docs


def _json_dict(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object like '{{}}': {text!r}")
    return value


def build_parser(prog: str = "mjdrive-train") -> argparse.ArgumentParser:
    """argparse parser with one option per :class:`TrainConfig` field, plus ``--resume``
    and ``--config``.

    Option defaults are ``argparse.SUPPRESS`` so that :func:`parse_args` can tell which
    options were given explicitly (those override a resumed run's saved config).
    """
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Train the mjdrive DQN (paper eq. 1, 9; fixed or dynamic start).",
        argument_default=argparse.SUPPRESS,
    )
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR (its config.json + checkpoint.pt); options given "
        "here override the saved config, e.g. a larger --max-episodes",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="start from this JSON object of config fields (a run's config.json, or any "
        'subset, e.g. {"lr": 0.0003}); options given here override it, and it overrides '
        "the saved config of --resume",
    )
    add_field_options(parser)
    return parser


def add_field_options(parser: argparse.ArgumentParser, exclude: tuple[str, ...] = ()) -> None:
    """Add ``--field-name`` for every :class:`TrainConfig` field not in ``exclude``.

    Args:
        parser: built with ``argument_default=argparse.SUPPRESS``, so that only the options
            given on the command line appear in the parsed namespace.
        exclude: field names to leave out.
    """
    docs = field_docs()
    defaults = TrainConfig()
    for f in dataclasses.fields(TrainConfig):
        if f.name in exclude:
            continue
        opt = "--" + f.name.replace("_", "-")
        default = getattr(defaults, f.name)
        helptext = (docs.get(f.name, "") + f" (default: {_fmt(default)})").replace("%", "%%")
        if isinstance(default, bool):
            parser.add_argument(opt, action=argparse.BooleanOptionalAction, help=helptext)
        elif isinstance(default, tuple):
            parser.add_argument(opt, type=int, nargs="+", metavar="W", help=helptext)
        elif isinstance(default, dict):
            parser.add_argument(opt, type=_json_dict, metavar="JSON", help=helptext)
        else:
            parser.add_argument(opt, type=type(default), help=helptext)


def _fmt(v: Any) -> str:
    if isinstance(v, dict):
        return json.dumps(v)
    if isinstance(v, tuple):
        return " ".join(map(str, v))
    return repr(v) if isinstance(v, str) else str(v)


def parse_args(argv: list[str] | None = None) -> tuple[TrainConfig, str | None, set[str]]:
    """Parse the command line.

    Precedence, lowest first: the defaults, the saved config of ``--resume``, the
    ``--config`` file, the options given.

    Returns:
        ``(config, resume_dir, explicitly_given_field_names)``; the given names include
        those of the ``--config`` file.
    """
    ns = vars(build_parser().parse_args(argv))
    resume = ns.pop("resume", None)
    config_file = ns.pop("config", None)
    if "hidden" in ns:
        ns["hidden"] = tuple(ns["hidden"])
    given = read_config_file(config_file) if config_file else {}
    given.update(ns)
    fields: dict = {}
    if resume:
        path = os.path.join(resume, "config.json")
        if not os.path.isfile(path):
            raise ValueError(
                f"--resume {resume}: {path} not found; pass a run folder written "
                "by mjdrive-train (runs/<name>)"
            )
        with open(path, encoding="utf-8") as f:
            fields = {**BEFORE_FIELD, **json.load(f)}
    fields.update(given)
    cfg = TrainConfig.from_dict(fields)
    if resume:  # resume in place even if the folder was moved or renamed
        cfg.runs_dir = os.path.dirname(os.path.normpath(resume)) or "."
        cfg.name = os.path.basename(os.path.normpath(resume))
    return cfg.validate(), resume, set(given)
