"""Setting up one training run for either loop: seeds, envs, learner, replay, resume, writer.

:func:`build_run` does everything both loops do before their first step, in the order that
makes a seed repeat a run exactly; :func:`checkpoint_payload` is what ``checkpoint.pt``
holds; :meth:`Run.close` releases the envs and files.
"""

from __future__ import annotations

import copy
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from mjdrive.train.actor_learner.actor import Actor
from mjdrive.train.actor_learner.envs import (
    EnvFn,
    get_env_rng_states,
    make_train_envs,
    set_env_rng_states,
)
from mjdrive.train.agent.learner import Learner
from mjdrive.train.agent.replay_buffer import ReplayBuffer
from mjdrive.train.config import TrainConfig
from mjdrive.train.policies.torch_policy import resolve_device
from mjdrive.train.policies.training_eval import Evaluator
from mjdrive.train.runs.checkpoint import (
    CheckpointError,
    check_compatible,
    load_checkpoint,
    rng_state,
    set_rng_state,
)
from mjdrive.train.runs.logger import RunLogger
from mjdrive.train.runs.session import RunState
from mjdrive.train.runs.start_priority import StartPriority

from mjdrive import run_folder

__all__ = ["Run", "build_run", "checkpoint_payload"]


@dataclass
class Run:
    """The parts of one run, built by :func:`build_run`."""

    cfg: TrainConfig
    run_dir: Path
    ckpt_path: Path
    device: torch.device
    envs: Any
    evaluator: Evaluator
    learner: Learner
    replay: ReplayBuffer
    state: RunState
    logger: RunLogger
    actor: Actor
    obs_dim: int
    n_actions: int
    resumed: bool
    start_priority: StartPriority | None = None
    """``--start-priority``'s failure window (``None``: off)."""

    def env_rng(self) -> list:
        """Task random states of the training envs (evaluations reseed their envs each time)."""
        return get_env_rng_states(self.envs)

    def close(self) -> None:
        """Close the writer, the evaluator and the envs."""
        self.logger.close()
        self.evaluator.close()
        self.envs.close()


def build_run(
    cfg: TrainConfig,
    *,
    resume: bool,
    env_fn: EnvFn | None,
    replay: type[ReplayBuffer] = ReplayBuffer,
    actor_on_cpu: bool = False,
    learner_on_cpu: bool = False,
) -> Run:
    """Seed, build and (with ``resume``) restore every part of a run.

    Args:
        cfg: the validated configuration.
        resume: continue from ``<run_dir>/checkpoint.pt``.
        env_fn: ``env_fn(start, seed) -> env``, or ``None`` for the run's mjdrive envs
            (training: ``mjdrive.vector.TrackVectorEnv``).
        replay: the replay buffer class (a shared-memory one for the actor-learner).
        actor_on_cpu: give the actor its own CPU copy of the Q-network (the actor-learner)
            instead of the learner's ``q_net``.
        learner_on_cpu: build this process's learner on the CPU whatever ``cfg.device`` (it
            only carries the state to a learner process that uses the device).

    Raises:
        ValueError: the run folder already holds a run and ``resume`` is False; a CUDA
            device was asked for and there is none.
        CheckpointError: the checkpoint to resume is missing, corrupt or does not match.
    """
    run_dir = Path(cfg.run_dir())
    ckpt_path = run_dir / run_folder.CHECKPOINT
    _check_run_folder(run_dir, ckpt_path, resume=resume)
    device = resolve_device(cfg.device)
    if cfg.torch_threads > 0 and (device.type == "cpu" or actor_on_cpu):
        torch.set_num_threads(cfg.torch_threads)

    explore_rng = _seed(cfg.seed)
    envs = make_train_envs(cfg, env_fn)
    obs_dim = int(np.prod(envs.single_observation_space.shape))
    n_actions = int(envs.single_action_space.n)
    evaluator = Evaluator(cfg, env_fn, run_dir, obs_dim, n_actions)
    if cfg.start_priority > 0:
        evaluator.start_priority = StartPriority(cfg, envs)
    learner = Learner(cfg, obs_dim, n_actions, "cpu" if learner_on_cpu else device)
    if cfg.init_from and not resume:
        learner.load_weights(cfg.init_from)
    buffer = replay(cfg.buffer_size, obs_dim, seed=cfg.seed + 1)
    state = RunState(cfg)

    ckpt = None
    if resume:
        ckpt = _restore(
            cfg,
            ckpt_path,
            envs=envs,
            learner=learner,
            state=state,
            buffer=buffer,
            explore_rng=explore_rng,
            obs_dim=obs_dim,
            n_actions=n_actions,
            priority=evaluator.start_priority,
        )
    logger = RunLogger(run_dir, cfg, resume_from=ckpt["counters"] if ckpt else None)
    actor = _make_actor(cfg, envs, learner, buffer, explore_rng, device, actor_on_cpu)
    return Run(
        cfg=cfg,
        run_dir=run_dir,
        ckpt_path=ckpt_path,
        device=device,
        envs=envs,
        evaluator=evaluator,
        learner=learner,
        replay=buffer,
        state=state,
        logger=logger,
        actor=actor,
        obs_dim=obs_dim,
        n_actions=n_actions,
        resumed=resume,
        start_priority=evaluator.start_priority,
    )


def _seed(seed: int) -> np.random.Generator:
    """Seed python, numpy and torch; the generator of the exploration draws."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    return np.random.default_rng(seed)


def _check_run_folder(run_dir: Path, ckpt_path: Path, *, resume: bool) -> None:
    """Refuse a resume without a checkpoint and a fresh run over an existing one, before
    anything is built (the envs take seconds)."""
    if resume and not ckpt_path.is_file():
        raise CheckpointError(
            f"cannot resume: {ckpt_path} does not exist; start a fresh run "
            "(drop --resume) or pass the right run folder"
        )
    if not resume and ckpt_path.exists():
        raise ValueError(
            f"run folder {run_dir} already holds a run (checkpoint.pt); continue "
            f"it with --resume {run_dir} or choose another --name"
        )


def _restore(
    cfg: TrainConfig,
    ckpt_path: Path,
    *,
    envs: Any,
    learner: Learner,
    state: RunState,
    buffer: ReplayBuffer,
    explore_rng: np.random.Generator,
    obs_dim: int,
    n_actions: int,
    priority: StartPriority | None,
) -> dict:
    """Load ``checkpoint.pt`` into the freshly built, freshly seeded parts and return it.

    Every random state a run draws from is restored here, after the seeding and the builds
    (which draw too), so that a resumed run draws what the uninterrupted one would have;
    scripts/check_resume_mutations.py deletes these restores one at a time (by their source
    text) to check that a test notices each.
    """
    ckpt = load_checkpoint(ckpt_path)
    check_compatible(ckpt_path, ckpt, obs_dim=obs_dim, n_actions=n_actions, hidden=cfg.hidden)
    learner.load_state_dict(ckpt, source=f"checkpoint {ckpt_path}")
    state.restore(ckpt)
    learner.updates = int(state.counters["updates"])
    set_rng_state(ckpt["rng"])
    explore_rng.bit_generator.state = ckpt["explore_rng"]
    if "buffer" in ckpt:
        buffer.load_state_dict(ckpt["buffer"])
    else:
        buffer.rng.bit_generator.state = ckpt["buffer_rng"]
    env_rng = ckpt.get("env_rng", [])
    set_env_rng_states(envs, env_rng[: cfg.num_envs])  # (0.2.0 added the eval env's)
    if priority is not None:  # the failure window, handed to the envs again
        priority.load_state_dict(ckpt.get("start_priority"))
    return ckpt


def _make_actor(
    cfg: TrainConfig,
    envs: Any,
    learner: Learner,
    buffer: ReplayBuffer,
    explore_rng: np.random.Generator,
    device: torch.device,
    actor_on_cpu: bool,
) -> Actor:
    """The actor: the learner's Q-network, or (``actor_on_cpu``) a CPU copy of it that the
    actor-learner refreshes with handed-over weights."""
    if actor_on_cpu:
        q_act, act_device = copy.deepcopy(learner.q_net).cpu(), torch.device("cpu")
    else:
        q_act, act_device = learner.q_net, device
    return Actor(
        envs,
        q_act,
        buffer,
        explore_rng=explore_rng,
        n_step=cfg.n_step,
        gamma=cfg.gamma,
        reward_scale=cfg.reward_scale,
        device=act_device,
        numpy_greedy=actor_on_cpu and cfg.numpy_actor,
    )


def checkpoint_payload(run: Run, learner_state: dict, buffer_rng: dict) -> dict:
    """What ``checkpoint.pt`` holds (see docs/TRAINING.md, the run folder).

    Args:
        run: the run.
        learner_state: :meth:`Learner.state_dict` (``q_net``, ``q_net_target``,
            ``optimizer``; its ``updates`` is what ``counters["updates"]`` says).
        buffer_rng: the replay sampling generator's state.
    """
    cfg = run.cfg
    payload = {
        "obs_dim": run.obs_dim,
        "n_actions": run.n_actions,
        "hidden": list(cfg.hidden),
        "config": cfg.to_dict(),
        "counters": dict(run.state.counters),
        "best": run.state.best,
        "q_net": learner_state["q_net"],
        "q_net_target": learner_state["q_net_target"],
        "optimizer": learner_state["optimizer"],
        "rng": rng_state(),
        "explore_rng": run.actor.explore_rng.bit_generator.state,
        "buffer_rng": buffer_rng,
        "env_rng": run.env_rng(),
    }
    if run.start_priority is not None:  # --start-priority's failure window
        payload["start_priority"] = run.start_priority.state_dict()
    if "q_net_policy" in learner_state:  # the --policy-ema average
        payload["q_net_policy"] = learner_state["q_net_policy"]
    if cfg.save_buffer:
        buf = run.replay.state_dict()
        buf["rng"] = buffer_rng
        payload["buffer"] = buf
    return payload
