"""The agents of the baselines (``benchmarks/baselines.py``): what each one is, on which id,
with which hyperparameters, and where those come from.

The SB3 agents take their hyperparameters from rl-baselines3-zoo (DLR-RM/rl-baselines3-zoo,
``hyperparams/{dqn,ppo,sac}.yml`` at commit 22e3ff2, 2026-04-23), the field's published
settings per env. No zoo entry is for a driving task with range sensors, so every agent takes
the entry of the env closest to mjdrive, and all of them the same one: **LunarLander-v3**
(discrete) and **LunarLanderContinuous-v3** (continuous). Why that env:

* it is the one zoo env with a discrete and a continuous version of the same task, as mjdrive
  has (``Discrete(7)`` / ``Box(2,)``; LunarLanderContinuous's action is a ``Box(2,)`` too);
* a small vector state (8 floats against mjdrive's 10) and an MLP policy;
* the same reward shape: dense shaping plus -100 for a crash and +100 for success, as
  mjdrive's eq. 2 has -100 for a collision and +100 for the goal;
* DQN, PPO and SAC all have a tuned (DQN, SAC) or published (PPO) entry for it.

What the zoo entry sets is used as it is, with two exceptions: ``n_timesteps`` (the zoo's
budget per env) is replaced by the baselines' one env-step budget for every row, and the
zoo's ``lin_X`` schedules are SB3's own ``LinearSchedule(X, 0, 1)`` (what the zoo's
``linear_schedule`` computes). Whatever the entry does not set is SB3's default. Fractions of
the budget (DQN's ``exploration_fraction``) are fractions of the baselines' budget.

The mjdrive reference DQN is ``mjdrive-train`` with the trainer's defaults
(``mjdrive.train.config.TrainConfig``) and the dynamic start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["ZOO", "Agent", "AGENTS", "sb3_kwargs", "agent_names"]

#: Where the SB3 agents' hyperparameters come from.
ZOO = {
    "repository": "https://github.com/DLR-RM/rl-baselines3-zoo",
    "commit": "22e3ff2450fd92033f7f032915e1f64894a09584",
    "date": "2026-04-23",
}
#: The zoo's LunarLander-v3 / LunarLanderContinuous-v3 PPO entries (the same settings).
_ZOO_PPO_LUNAR = {
    "n_steps": 1024,
    "batch_size": 64,
    "gae_lambda": 0.98,
    "gamma": 0.999,
    "n_epochs": 4,
    "ent_coef": 0.01,
}


@dataclass(frozen=True)
class Agent:
    """One agent of the baselines.

    Attributes:
        name: the agent's name on the command line (``sb3-dqn``).
        title: its name in the table.
        algorithm: the SB3 class (``DQN``, ``PPO``, ``SAC``), or ``mjdrive-dqn``.
        continuous: it trains on the continuous id (``Box(2,)`` actions) instead of the
            discrete one.
        n_envs: cars stepped side by side (the zoo entry's ``n_envs``; SB3's default 1).
        hyperparameters: the SB3 keyword arguments, JSON-ready (``lin_X`` for a linear
            schedule from X to 0); empty for mjdrive-dqn (the trainer's defaults).
        source: where the hyperparameters come from, in words.
    """

    name: str
    title: str
    algorithm: str
    continuous: bool
    n_envs: int
    hyperparameters: dict[str, Any] = field(default_factory=dict)
    source: str = ""

    @property
    def env_id(self) -> str:
        """The Gymnasium id the agent trains on (the dynamic start; the env's version 1)."""
        if self.continuous:
            return "mjdrive/TrackContinuousDynamicStart-v1"
        return "mjdrive/TrackDynamicStart-v1"

    @property
    def is_sb3(self) -> bool:
        return self.algorithm != "mjdrive-dqn"


def _zoo(algo: str, env: str) -> str:
    return f"rl-baselines3-zoo hyperparams/{algo}.yml, entry {env} (commit {ZOO['commit'][:7]})"


AGENTS: dict[str, Agent] = {
    a.name: a
    for a in (
        Agent(
            "sb3-dqn",
            "SB3 DQN",
            "DQN",
            continuous=False,
            n_envs=1,
            hyperparameters={
                "learning_rate": 6.3e-4,
                "batch_size": 128,
                "buffer_size": 50_000,
                "learning_starts": 0,
                "gamma": 0.99,
                "target_update_interval": 250,
                "train_freq": 4,
                "gradient_steps": -1,
                "exploration_fraction": 0.12,
                "exploration_final_eps": 0.1,
                "policy_kwargs": {"net_arch": [256, 256]},
            },
            source=_zoo("dqn", "LunarLander-v3"),
        ),
        Agent(
            "sb3-ppo",
            "SB3 PPO",
            "PPO",
            continuous=False,
            n_envs=16,
            hyperparameters=dict(_ZOO_PPO_LUNAR),
            source=_zoo("ppo", "LunarLander-v3"),
        ),
        Agent(
            "sb3-sac",
            "SB3 SAC",
            "SAC",
            continuous=True,
            n_envs=1,
            hyperparameters={
                "batch_size": 256,
                "learning_rate": "lin_7.3e-4",
                "buffer_size": 1_000_000,
                "ent_coef": "auto",
                "gamma": 0.99,
                "tau": 0.01,
                "train_freq": 1,
                "gradient_steps": 1,
                "learning_starts": 10_000,
                "policy_kwargs": {"net_arch": [400, 300]},
            },
            source=_zoo("sac", "LunarLanderContinuous-v3"),
        ),
        Agent(
            "sb3-ppo-continuous",
            "SB3 PPO",
            "PPO",
            continuous=True,
            n_envs=16,
            hyperparameters=dict(_ZOO_PPO_LUNAR),
            source=_zoo("ppo", "LunarLanderContinuous-v3"),
        ),
        Agent(
            "mjdrive-dqn",
            "mjdrive DQN",
            "mjdrive-dqn",
            continuous=False,
            n_envs=4,  # the trainer's default --num-envs
            source="mjdrive-train with the trainer's defaults (mjdrive.train.config.TrainConfig) "
            "and --start dynamic; the budget as --max-env-steps (--max-episodes 0), --device "
            "cpu, --no-progress",
        ),
    )
}


def agent_names() -> list[str]:
    """The agents' names, in the table's order."""
    return list(AGENTS)


def _schedule(value: Any) -> Any:
    """A zoo ``lin_X`` string -> SB3's ``LinearSchedule(X, 0, 1)``; anything else as it is."""
    if isinstance(value, str) and value.startswith("lin_"):
        from stable_baselines3.common.utils import LinearSchedule

        return LinearSchedule(float(value[4:]), 0.0, 1.0)
    return value


def sb3_kwargs(agent: Agent) -> dict[str, Any]:
    """The keyword arguments of the agent's SB3 class (schedules made SB3 objects)."""
    if not agent.is_sb3:
        raise ValueError(f"{agent.name} is not an SB3 agent")
    kwargs = {k: _schedule(v) for k, v in agent.hyperparameters.items()}
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = dict(kwargs["policy_kwargs"])
    return kwargs
