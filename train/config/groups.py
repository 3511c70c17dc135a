"""The groups of :class:`~mjdrive.train.config.TrainConfig`, each a dataclass of the fields of
one concern that checks its own values.

A field is declared with :func:`opt`: its default, its help text (the ``--flag``'s help in
``mjdrive-train --help`` and the field's entry in the docs) and the checks every group runs
on its fields (the type of the default, the ``choices``, an integer ``minimum``). A group's
:meth:`~ConfigGroup.validate` runs those, then the checks that relate the group's fields to
each other; the checks across groups are :meth:`TrainConfig.validate
<mjdrive.train.config.TrainConfig.validate>`'s.

A new group: a dataclass here (a ``title``, its fields, a ``validate`` that calls
``self._check_declared(<Group>)``), then a base of ``TrainConfig`` and an entry of ``GROUPS``
(train_config.py). Field names must stay unique across groups: ``cfg.<field>`` is flat.

Why one module of ~620 lines: the ten groups are the one list of fields a user reads, in the
order ``mjdrive-train --help`` shows them; each group is ~50 lines of declarations (a field
with its help text takes 4-6 lines) and checks.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar

__all__ = [
    "opt",
    "ConfigGroup",
    "RunConfig",
    "LoopConfig",
    "EnvConfig",
    "NetworkConfig",
    "TargetConfig",
    "ReplayConfig",
    "ExplorationConfig",
    "FineTuneConfig",
    "StopConfig",
    "EvalConfig",
    "SpeedConfig",
]

START_CHOICES = ("fixed", "dynamic")
LOSS_CHOICES = ("huber", "mse")
MODE_CHOICES = ("sync", "async")
ASYNC_LEARNER_CHOICES = ("process", "thread")
BEST_BY_CHOICES = ("fixed", "starts")
EPS_UNIT_CHOICES = ("episode", "step")
DEVICE_CHOICES_HINT = "'auto', 'cpu', 'cuda' or 'cuda:N'"


def opt(
    default: Any, help: str, *, choices: tuple[str, ...] = (), minimum: int | None = None
) -> Any:
    """A config field: ``dataclasses.field`` with its help text and checks in ``metadata``.

    Args:
        default: the default value; a dict or list is copied for each instance.
        help: what the field does, in sentences: the ``--flag``'s help and the docs' entry.
        choices: the names the field takes (checked by :meth:`ConfigGroup.validate`).
        minimum: an integer field's lowest value (1: a positive count, 0: a count >= 0).
    """
    metadata = {"help": help, "choices": tuple(choices), "minimum": minimum}
    if isinstance(default, (dict, list)):
        factory = functools.partial(copy.deepcopy, default)
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def field_default(f: dataclasses.Field) -> Any:
    """The default value of dataclass field ``f`` (a fresh one for a factory)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def coerce(name: str, value: Any, default: Any) -> Any:
    """``value`` (e.g. from JSON) as the type of the field's ``default``, or a ValueError
    naming the field and the type it needs (an int is taken for a float, a list for a
    tuple)."""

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
            raise bad("a JSON object (dict), e.g. '{}'")
        return value
    return value


class ConfigGroup:
    """What every group shares: the checks driven by each field's :func:`opt` metadata."""

    #: The group's heading in ``mjdrive-train --help`` and the docs.
    title: ClassVar[str] = ""

    def validate(self) -> None:
        """Check this group's fields; raise ValueError naming the field and the fix."""
        self._check_declared(type(self))

    def _bad(self, name: str, why: str) -> None:
        """Raise the ValueError of field ``name``: its value and ``why`` (with the fix)."""
        raise ValueError(f"config field '{name}'={getattr(self, name)!r} {why}")

    def _check_declared(self, group: type) -> None:
        """The type, ``choices`` and ``minimum`` of every field that ``group`` declares."""
        for f in dataclasses.fields(group):
            value = getattr(self, f.name)
            coerce(f.name, value, field_default(f))
            choices = f.metadata.get("choices")
            if choices and value not in choices:
                flag = "--" + f.name.replace("_", "-")
                self._bad(
                    f.name, f"is unknown; use one of {list(choices)} ({flag} {'|'.join(choices)})"
                )
            minimum = f.metadata.get("minimum")
            if minimum is not None and value < minimum:
                self._bad(
                    f.name,
                    "must be a positive integer" if minimum == 1 else "must be an integer >= 0",
                )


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
        "Track: a shipped name ('paper', 'oval') or a path to a centerline CSV.",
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


#: The EnvConfig fields that build the mjdrive task, which ``--env-id`` replaces.
MJDRIVE_TASK_FIELDS = ("track", "start", "task_kwargs", "environment_kwargs")


@dataclass
class NetworkConfig(ConfigGroup):
    """The Q-network and its optimiser: widths, the learning-rate schedule, gradient
    clipping, the CPU's denormal mode and the evaluated weight average."""

    title: ClassVar[str] = "Q-network and optimiser"

    hidden: tuple[int, ...] = opt((256, 256), "Hidden layer widths of the Q-network MLP.")
    lr: float = opt(3e-4, "Adam learning rate (the start of the decay when lr_decay_steps > 0).")
    lr_decay_steps: int = opt(
        650_000,
        "Decay the learning rate linearly over this many env steps (0: constant lr).",
        minimum=0,
    )
    lr_decay_start: int = opt(650_000, "Env step at which the linear lr decay begins.", minimum=0)
    lr_final: float = opt(3e-5, "Learning rate at the end of the decay (and after it).")
    max_grad_norm: float = opt(10.0, "Clip the gradient to this global L2 norm (0 disables).")
    flush_denormal: bool = opt(
        True,
        "Flush denormal floats to zero during each gradient step (the CPU's FTZ/DAZ modes): "
        "Adam's second moments of dead ReLU units decay into the denormal range, where x86 "
        "arithmetic is many times slower (benchmarks/train_speed.py measures the update; the "
        'figures are in docs/TRAINING.md, "Throughput"). Values below 1.2e-38 become 0; the '
        "env and the actor are not affected. --no-flush-denormal: IEEE denormals.",
    )
    policy_ema: float = opt(
        0.0,
        "Evaluate, keep (best.pt) and ship an exponential moving average of the online "
        "Q-network's weights, moved toward them by this rate after every gradient step (a "
        "horizon of about 1/rate updates), instead of the online network itself; the actor "
        "still explores with the online network. Averaging smooths the policy churn of DQN, "
        "where a greedy policy that drove a full lap loses it within the next 50 episodes. 0: "
        "off.",
    )

    def validate(self) -> None:
        """Positive widths, a positive lr (and a final lr in [0, lr] for a decay), a gradient
        norm >= 0 and an average rate in [0, 1)."""
        self._check_declared(NetworkConfig)
        if not self.hidden or any(int(h) <= 0 for h in self.hidden):
            self._bad("hidden", "must be one or more positive layer widths, e.g. --hidden 256 256")
        if not (math.isfinite(self.lr) and self.lr > 0):
            self._bad("lr", "must be a positive learning rate, e.g. 1e-4")
        if self.lr_decay_steps > 0 and not (
            math.isfinite(self.lr_final) and 0 <= self.lr_final <= self.lr
        ):
            self._bad("lr_final", f"must be in [0, lr={self.lr}] for a decay, e.g. --lr-final 3e-5")
        if not (math.isfinite(self.max_grad_norm) and self.max_grad_norm >= 0):
            self._bad("max_grad_norm", "must be >= 0 (0 disables clipping)")
        if not (math.isfinite(self.policy_ema) and 0.0 <= self.policy_ema < 1.0):
            self._bad(
                "policy_ema", "must be in [0, 1): 0 = off, e.g. 5e-5 for a ~20k-update average"
            )


@dataclass
class TargetConfig(ConfigGroup):
    """The TD target of eq. 1 and its loss: discount, n-step return, Double DQN, the target
    network's sync, the reward scale."""

    title: ClassVar[str] = "DQN target"

    gamma: float = opt(0.99, "Discount factor of eq. 1.")
    n_step: int = opt(
        3,
        "Bootstrap after this many env steps (n-step return, Rainbow); 1 = the paper's eq. 1.",
        minimum=1,
    )
    double_dqn: bool = opt(
        True,
        "Double DQN target (online argmax, target evaluation); --no-double-dqn = plain DQN.",
    )
    loss: str = opt(
        "mse",
        "TD loss: 'mse' or 'huber' (smooth L1, delta 1, as in DQN and SB3). With the paper's "
        "+-100 rewards a crash's TD error is ~100, where Huber's gradient is capped at 1 and "
        "mse's is not; only mse runs completed the paper track.",
        choices=LOSS_CHOICES,
    )
    reward_scale: float = opt(
        1.0,
        "Rewards are multiplied by this before they enter the replay buffer (the learner's "
        "units only; metrics stay in the env's units).",
    )
    target_update_interval: int = opt(
        1_000,
        "Gradient updates between target syncs (hard copy when tau = 1).",
        minimum=1,
    )
    tau: float = opt(
        1.0,
        "Target sync rate: 1 = hard copy; 0 < tau < 1 = Polyak average at each sync.",
    )

    def validate(self) -> None:
        """Types, choices and counts, a discount in [0, 1], a sync rate in (0, 1] and a
        positive reward scale."""
        self._check_declared(TargetConfig)
        if not (0.0 <= self.gamma <= 1.0):
            self._bad("gamma", "must be in [0, 1], e.g. 0.99")
        if not (math.isfinite(self.reward_scale) and self.reward_scale > 0):
            self._bad("reward_scale", "must be a positive factor, e.g. 0.01 (1 = unscaled)")
        if not (0.0 < self.tau <= 1.0):
            self._bad("tau", "must be in (0, 1]; 1 = hard target copy, e.g. 0.005 for Polyak")


@dataclass
class ReplayConfig(ConfigGroup):
    """The replay buffer and the update-to-data ratio: capacity, minibatch, warm-up, how
    often the learner updates."""

    title: ClassVar[str] = "replay and update rate"

    buffer_size: int = opt(
        1_000_000,
        "Replay buffer capacity in transitions (86 bytes each for the 10-float state).",
        minimum=1,
    )
    batch_size: int = opt(128, "Minibatch size of each gradient step.", minimum=1)
    learning_starts: int = opt(
        5_000,
        "Env steps collected before the first gradient step.",
        minimum=0,
    )
    train_freq: int = opt(
        4,
        "Do `gradient_steps` updates every `train_freq` env steps (summed over all envs).",
        minimum=1,
    )
    gradient_steps: int = opt(1, "Gradient steps per training round.", minimum=1)

    def validate(self) -> None:
        """Counts, and a minibatch that fits the buffer."""
        self._check_declared(ReplayConfig)
        if self.batch_size > self.buffer_size:
            self._bad(
                "batch_size",
                f"must be <= buffer_size={self.buffer_size}; lower --batch-size "
                "or raise --buffer-size",
            )


@dataclass
class ExplorationConfig(ConfigGroup):
    """Eq. 9's epsilon schedule: eps = 1, then a power-law decay to a floor."""

    title: ClassVar[str] = "exploration (eq. 9)"

    eps_unit: str = opt(
        "episode",
        "What drives eq. 9: 'episode' (paper) or 'step' (then the counts below are env steps).",
        choices=EPS_UNIT_CHOICES,
    )
    exploration_episodes: int = opt(
        100,
        "eps = 1 for episodes 1..exploration_episodes (eq. 9; the paper's 1000).",
        minimum=0,
    )
    eps_k_max: int = opt(
        3_000,
        "k_max of eq. 9: eps reaches eps_min at the latest at this episode (the paper's 40 000).",
    )
    eps_power: float = opt(2.0, "Power-law exponent p of eq. 9.")
    eps_start: float = opt(0.95, "eps at the first decay episode (the paper's 95 %).")
    eps_min: float = opt(0.05, "Floor of eps during the decay (the paper's 5 %).")

    def validate(self) -> None:
        """Probabilities in [0, 1] with eps_min <= eps_start, a positive power, and a decay
        that ends after the eps = 1 phase."""
        self._check_declared(ExplorationConfig)
        for name in ("eps_start", "eps_min"):
            if not (0.0 <= getattr(self, name) <= 1.0):
                self._bad(name, "must be a probability in [0, 1]")
        if self.eps_min > self.eps_start:
            self._bad("eps_min", f"must be <= eps_start={self.eps_start}")
        if self.eps_power <= 0:
            self._bad("eps_power", "must be > 0 (the exponent p of eq. 9), e.g. 2")
        if self.eps_k_max <= self.exploration_episodes:
            self._bad("eps_k_max", f"must be > exploration_episodes={self.exploration_episodes}")


@dataclass
class FineTuneConfig(ConfigGroup):
    """Fine-tuning: from other weights (--init-from), and the phase after the first full
    traversal (its eps, lr and length)."""

    title: ClassVar[str] = "fine-tuning"

    init_from: str = opt(
        "",
        "Start a fresh run from the Q-network weights of this best.pt or checkpoint.pt "
        "(fine-tuning a trained policy); optimizer, replay buffer and counters start fresh. A "
        "resumed run continues from its own checkpoint and ignores this.",
    )
    fine_tune_lr: float = opt(
        0.0,
        "Learning rate from the first full traversal in a greedy eval on (the fine-tuning "
        "phase), where it is lower than the decay's; 0: the decay's throughout.",
    )
    fine_tune_eps: float = opt(
        0.01,
        "Fixed eps after the first full traversal in a greedy eval (paper 1 %); <0 disables.",
    )
    fine_tune_episodes: int = opt(
        -1,
        "Stop this many episodes after the first full traversal (-1: do not stop on this).",
    )

    def validate(self) -> None:
        """An lr >= 0, an eps <= 1 (< 0: off) and a length of -1 (off) or more."""
        self._check_declared(FineTuneConfig)
        if not (math.isfinite(self.fine_tune_lr) and 0.0 <= self.fine_tune_lr):
            self._bad("fine_tune_lr", "must be >= 0 (0: the lr schedule's throughout), e.g. 3e-5")
        if self.fine_tune_eps > 1.0:
            self._bad(
                "fine_tune_eps", "must be <= 1 (a probability), or < 0 to disable fine-tuning"
            )
        if self.fine_tune_episodes < -1:
            self._bad("fine_tune_episodes", "must be -1 (off) or >= 0")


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
        "Greedy episodes per evaluation (the fixed start is deterministic).",
        minimum=1,
    )
    eval_starts: int = opt(
        0,
        "At each evaluation also drive greedily from this many start points drawn along the "
        "track, the same points every time (one fixed-start drive is a lottery over nearby "
        "weights); eval.csv gains starts_distance (mean, m) and starts_completed. 0: off.",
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


@dataclass
class SpeedConfig(ConfigGroup):
    """The speed switches of the update and the actor (train/agent/fast_paths.py;
    docs/TRAINING.md, "The update and its speed switches"). Each replaces one stock torch call
    of the reference update; all off (with --no-flush-denormal and --no-pin-learner) is the
    stock update. The defaults are what the trainer did before the switches existed."""

    title: ClassVar[str] = "speed switches"

    fused_adam: bool = opt(
        True,
        "Adam's fused kernel (torch.optim.Adam(fused=True)); the update's bits differ from the "
        "stock (foreach) Adam in the last place. --no-fused-adam: the stock Adam.",
    )
    fast_clip: bool = opt(
        True,
        "Set the grads to None and clip their norm on a parameter list looked up once, bit for "
        "bit what optimizer.zero_grad(set_to_none=True) and torch.nn.utils.clip_grad_norm_ do. "
        "--no-fast-clip: the stock calls.",
    )
    layer_cache: bool = opt(
        True,
        "Run the Q-networks' forward as F.linear / relu_ on their parameters looked up once, "
        "bit for bit the nn.Sequential forward. --no-layer-cache: the module calls.",
    )
    compile_update: bool = opt(
        False,
        "torch.compile the TD loss (forward and backward; needs a C++ compiler on the CPU and "
        "costs tens of seconds at the start of each process); the bits may differ from eager.",
    )
    numpy_actor: bool = opt(
        True,
        "--mode async: the actor picks its greedy actions by numpy on views of its CPU weights "
        "instead of a torch forward (a near-tie may pick another action). --mode sync always "
        "uses the torch forward, so that a seed repeats a run.",
    )

    def validate(self) -> None:
        """Booleans; compile_update needs torch.compile to work here."""
        for name in ("fused_adam", "fast_clip", "layer_cache", "compile_update", "numpy_actor"):
            if not isinstance(getattr(self, name), bool):
                flag = name.replace("_", "-")
                self._bad(name, f"must be true or false (--{flag} or --no-{flag})")
        self._check_declared(SpeedConfig)
        if self.compile_update:
            from mjdrive.train.agent.fast_paths import compile_unavailable

            why = compile_unavailable(getattr(self, "device", "cpu"))
            if why:
                self._bad("compile_update", f"cannot run here: {why}")
