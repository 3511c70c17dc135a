"""The learner's groups of :class:`~mjdrive.train.config.TrainConfig`, each a dataclass of
the fields of one concern that checks its own values (:mod:`.fields`): the Q-network and its
optimiser, the DQN target, replay and the update rate, eq. 9's exploration, fine-tuning, and
the speed switches of the update. The groups around the learner (run folder, loop,
environment, stopping, evaluation) are in :mod:`.run_groups`.

A new group: a dataclass in one of the two group modules (a ``title``, its fields, a
``validate`` that calls ``self._check_declared(<Group>)``), then a base of ``TrainConfig`` and
an entry of ``GROUPS`` (train_config.py). Field names must stay unique across groups:
``cfg.<field>`` is flat.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from mjdrive.train.config.fields import ConfigGroup, opt

from mjdrive.start_focus import DEFAULT_LEAD, DEFAULT_SPREAD

__all__ = [
    "NetworkConfig",
    "TargetConfig",
    "ReplayConfig",
    "ExplorationConfig",
    "FineTuneConfig",
    "SpeedConfig",
]

LOSS_CHOICES = ("huber", "mse")
EPS_UNIT_CHOICES = ("episode", "step")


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
    traversal (its eps, lr, policy average, prioritised starts and length)."""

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
    fine_tune_policy_ema: float = opt(
        0.0,
        "Rate of the --policy-ema average from the first full traversal on (a slower average "
        "holds a lap that has shortened; a fast one before it lets the first traversal show "
        "early). Needs --policy-ema > 0; 0: --policy-ema's rate throughout.",
    )
    start_priority: float = opt(
        0.0,
        "Prioritised starts (--start dynamic): from the first full traversal on, this share "
        "of the dynamic start draws puts the car 'lead' to 'lead + spread' m before a place "
        "where a greedy evaluation drive of the last --start-priority-window evaluations "
        "failed (fixed-start and --eval-starts drives alike; a failure drawn uniformly); the "
        "rest stay the task's. 0: off, the paper's uniform dynamic start.",
    )
    start_priority_window: int = opt(
        10,
        "--start-priority: the failures of this many last evaluations are the places to "
        "start before.",
        minimum=1,
    )
    start_priority_lead: float = opt(
        DEFAULT_LEAD,
        "--start-priority: metres between a failure and the latest start put before it.",
    )
    start_priority_spread: float = opt(
        DEFAULT_SPREAD,
        "--start-priority: metres before that over which those starts spread uniformly.",
    )

    def validate(self) -> None:
        """An lr >= 0, an eps <= 1 (< 0: off), a length of -1 (off) or more, and a start
        priority share in [0, 1) with a lead and spread >= 0."""
        self._check_declared(FineTuneConfig)
        if not (math.isfinite(self.fine_tune_lr) and 0.0 <= self.fine_tune_lr):
            self._bad("fine_tune_lr", "must be >= 0 (0: the lr schedule's throughout), e.g. 3e-5")
        if self.fine_tune_eps > 1.0:
            self._bad(
                "fine_tune_eps", "must be <= 1 (a probability), or < 0 to disable fine-tuning"
            )
        if self.fine_tune_episodes < -1:
            self._bad("fine_tune_episodes", "must be -1 (off) or >= 0")
        rate = self.fine_tune_policy_ema
        if not (math.isfinite(rate) and 0.0 <= rate <= 1.0):
            self._bad("fine_tune_policy_ema", "must be a rate in [0, 1] (0: off), e.g. 1e-5")
        if rate > 0 and not getattr(self, "policy_ema", 0.0) > 0:
            self._bad(
                "fine_tune_policy_ema",
                "changes the rate of the --policy-ema average, which is off: give --policy-ema "
                "RATE too (e.g. --policy-ema 3e-5 --fine-tune-policy-ema 1e-5)",
            )
        if not (math.isfinite(self.start_priority) and 0.0 <= self.start_priority < 1.0):
            self._bad(
                "start_priority",
                "must be a share in [0, 1) of the start draws (0: off; 1 would leave no "
                "uniform start), e.g. 0.3",
            )
        for name in ("start_priority_lead", "start_priority_spread"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                self._bad(name, "must be >= 0 metres, e.g. 150")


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
