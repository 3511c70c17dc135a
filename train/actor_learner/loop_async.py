"""The actor-learner trainer (``--mode async``): env steps and updates overlap.

This process is the actor: it steps the vector env with epsilon-greedy actions from a local
CPU copy of the Q-network, fills the shared-memory replay, and tells the learner (its own
process, or a thread with ``--async-learner thread``) how many updates the update-to-data
ratio allows. The learner never runs ahead of that count; the actor waits while the learner
is more than ``--max-update-lag`` updates behind it. Weights come back every
``--weight-sync-every`` updates. Greedy evaluations run in a background thread on a frozen
copy of the actor's weights (of the ``--policy-ema`` average, if on), so neither side stops
for them. With ``--pin-learner`` the learner process has a core of its own
(:mod:`mjdrive.train.actor_learner.affinity`). A checkpoint asks the learner
for its state between two updates. If the learner dies, the actor writes a checkpoint with the
learner's last handed-over state and raises :class:`LearnerDied`.
"""

from __future__ import annotations

import time

import torch
from mjdrive.train.actor_learner.actor import Episode
from mjdrive.train.actor_learner.affinity import (
    CoreSplit,
    allowed_cores,
    learner_split,
    pin_this_thread,
)
from mjdrive.train.actor_learner.envs import EnvFn
from mjdrive.train.actor_learner.learner_worker import LearnerWorker
from mjdrive.train.actor_learner.shared import SharedReplayBuffer
from mjdrive.train.agent.learner import UpdateBudget
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.build import Run, build_run, checkpoint_payload
from mjdrive.train.runs.session import Checkpointer, LearnerDied, StopSignals, stop_reason

__all__ = ["train_async", "LEARNER_REPORT"]

#: The actor-learner's report in the run folder (ratio, lag, waits), rewritten at checkpoints.
LEARNER_REPORT = "learner.json"


def _report(
    run: Run, worker: LearnerWorker, budget: UpdateBudget, actor_wait: float, actor_cpu0: float
) -> dict:
    """learner.json: the ratio achieved, the lag, and where the time went (this process)."""
    cfg, c = run.cfg, run.state.counters
    return {
        "mode": "async",
        "async_learner": cfg.async_learner,
        "device": str(run.device),
        "env_steps": c["env_steps"],
        "updates": c["updates"],
        "updates_due": budget.due,
        "updates_per_env_step": c["updates"] / max(c["env_steps"], 1),
        "target_updates_per_env_step": cfg.gradient_steps / cfg.train_freq,
        "update_lag": budget.due - c["updates"],
        "max_update_lag": cfg.max_update_lag,
        "weight_sync_every": cfg.weight_sync_every,
        "max_policy_lag_updates": cfg.max_update_lag + cfg.weight_sync_every,
        "learner_cores": sorted(worker.cores) if worker.cores else None,
        "actor_wait_s": actor_wait,
        "learner_wait_s": worker.ctl.get("learner_wait_s"),
        "actor_cpu_s": time.thread_time() - actor_cpu0,
        "learner_cpu_s": worker.ctl.get("learner_cpu_s"),
        "wall_time_this_process": run.state.elapsed(),
    }


def train_async(cfg: TrainConfig, *, resume: bool, env_fn: EnvFn | None) -> dict:
    """Train with the actor-learner; see :func:`mjdrive.train.dqn.train`."""
    process = cfg.async_learner == "process"
    cores = learner_split(allowed_cores()) if process and cfg.pin_learner else None
    if cores is not None:  # the env threads (and so their count) follow this thread's cores
        pin_this_thread(cores.actor)
    try:
        return _AsyncTrainer(cfg, resume, env_fn, process, cores).train()
    finally:
        if cores is not None:
            pin_this_thread(cores.all)  # train() may be called again from the same thread


class _AsyncTrainer:
    """One actor-learner run: its parts, the actor's loop and the learner's tallies.

    A class rather than one long function so that the loop's steps can be methods of their
    own while the checkpoint payload (:meth:`payload`, called from inside the loop) still
    reads the current ``actor_wait`` and ``actor_cpu0``.
    """

    def __init__(
        self,
        cfg: TrainConfig,
        resume: bool,
        env_fn: EnvFn | None,
        process: bool,
        cores: CoreSplit | None,
    ) -> None:
        """Build the run, the update budget, the learner worker (not started yet) and the
        checkpointer, in this order."""
        run = build_run(
            cfg,
            resume=resume,
            env_fn=env_fn,
            replay=SharedReplayBuffer,
            actor_on_cpu=True,
            learner_on_cpu=process,
        )
        if cores is not None:
            run.evaluator.thread_cores = cores.all  # background evaluations may run anywhere
        if process:  # --torch-threads is the learner's; the actor's forward pass is tiny
            torch.set_num_threads(1)
        self.cfg, self.run = cfg, run
        self.actor, self.replay, self.state = run.actor, run.replay, run.state
        self.evaluator, self.logger, self.c = run.evaluator, run.logger, run.state.counters
        c = self.c
        # updates that were due but not done at the checkpoint stay due if their data is back
        # (--save-buffer); without the buffer they are dropped, as the synchronous loop never
        # has them: the learner would wait for a refill the throttled actor could not make
        carried = max(c.get("updates_due", 0), c["updates"]) if len(self.replay) else c["updates"]
        self.budget = UpdateBudget(cfg, due=carried)
        self.worker = LearnerWorker(
            cfg, run.learner, self.replay, backend=cfg.async_learner, cores=cores and cores.learner
        )
        self.actor_wait, self.actor_cpu0 = 0.0, time.thread_time()
        self.ckpt = Checkpointer(run.ckpt_path, cfg, self.state, self.payload, logs=self.logger)

    def payload(self) -> dict:
        """checkpoint.pt's contents, with the learner's state of now (and learner.json)."""
        c, worker, budget = self.c, self.worker, self.budget
        self.evaluator.poll(self.state, self.logger, wait=True)  # evaluations started before
        snap = worker.snapshot()
        c["updates"] = int(snap["learner"]["updates"])
        c["updates_due"] = budget.due
        self.logger.write_json(
            LEARNER_REPORT, _report(self.run, worker, budget, self.actor_wait, self.actor_cpu0)
        )
        return checkpoint_payload(self.run, snap["learner"], snap["buffer_rng"])

    def train(self) -> dict:
        """Start the learner, act until a stop, write the last checkpoint, close everything.

        A learner that dies is reported with a checkpoint of its last handed-over state.
        """
        run, worker, state, c = self.run, self.worker, self.state, self.c
        reason, stop = None, None
        try:
            worker.start()
            worker.wait_running()  # setup, like building the envs: not on the run's clock
            state.start_clock()
            self.actor_cpu0 = time.thread_time()
            self.actor.reset(state.eps_now())
            with StopSignals() as stop:
                while reason is None:
                    reason = self._step(stop)
                if stop.signum is None:  # the learner catches up: the ratio holds
                    self.actor_wait += worker.throttle(0)
                self.ckpt.save()
                worker.check()  # a learner that died during the final checkpoint
                wall = state.elapsed()  # training ends here; closing the learner is teardown
        except LearnerDied as exc:
            msg = str(exc)
            try:
                self.ckpt.save()  # with the learner state it last handed over
                where = (
                    f"checkpoint.pt holds the actor's counters (episode {c['episodes']}, env "
                    f"step {c['env_steps']}) and the learner state of update {c['updates']}; "
                    f"resume with: mjdrive-train --resume {run.run_dir}"
                )
            except Exception as save_exc:  # noqa: BLE001  (report, do not mask the death)
                where = f"writing the checkpoint failed too ({save_exc})"
            raise LearnerDied(f"{msg}\n{where}") from None
        finally:
            worker.close()
            run.close()
        return self._result(reason, stop.signum, wall)

    def _step(self, stop: StopSignals) -> str | None:
        """One vector step of the actor: act, let the learner learn, handle the episode ends;
        returns the stop reason, or None to go on."""
        cfg, c, actor, worker, budget = self.cfg, self.c, self.actor, self.worker, self.budget
        state, logger = self.state, self.logger
        worker.check()  # the learner is alive, or LearnerDied
        worker.pull_weights(actor.q_net)
        # act: epsilon-greedy in every env, transitions into the shared replay
        finished = actor.step()
        c["env_steps"] += actor.n
        # learn: allow the updates the ratio gives; wait if the learner lags too far
        budget.add(actor.n, c["env_steps"], len(self.replay))
        worker.allow(budget.due, c["env_steps"], c["first_traversal_episode"] is not None)
        self.actor_wait += worker.throttle(cfg.max_update_lag, stop)
        c["updates"] = worker.updates_done
        self.evaluator.poll(state, logger)  # finished background evaluations
        # episode ends: log, evaluate, stop checks, checkpoint
        reason = None
        for ep in finished:
            if reason is not None:
                break
            reason = self._episode_end(ep)
        reason = reason or stop_reason(cfg, c, state.elapsed()) or stop.reason()
        if reason is None:
            self.ckpt.maybe(episode_end=False)
        logger.progress(state.eps_now(), state.best, c["env_steps"], lag=budget.due - c["updates"])
        return reason

    def _episode_end(self, ep: Episode) -> str | None:
        """Log one finished episode, start an evaluation if one is due, check the stops and
        the checkpoint; returns the stop reason, or None."""
        cfg, c, worker, budget = self.cfg, self.c, self.worker, self.budget
        state, logger, evaluator = self.state, self.logger, self.evaluator
        c["episodes"] += 1
        logger.episode(ep, c["episodes"], c["env_steps"], state.wall())
        logger.train_stats(worker.take_stats(), c["updates"], worker.lr, c["env_steps"])
        logger.scalar("async/update_lag", budget.due - c["updates"], c["env_steps"])
        logger.scalar("async/updates_per_env_step", c["updates"] / c["env_steps"], c["env_steps"])
        if evaluator.due(c["episodes"]):
            evaluator.poll(state, logger, wait=True)  # one at a time
            policy = worker.pull_policy(self.actor.q_net)
            evaluator.submit(policy, dict(c), state.wall())
        reason = stop_reason(cfg, c, state.elapsed())
        if reason is None:
            self.ckpt.maybe(episode_end=True)
        self.actor.ep_eps[ep.env] = state.eps_now()  # the epsilon of the new episode
        return reason

    def _result(self, reason: str | None, interrupted: int | None, wall: float) -> dict:
        """What :func:`train_async` returns (after the teardown: the actor's CPU time)."""
        c, worker, budget, state = self.c, self.worker, self.budget, self.state
        return {
            "episodes": c["episodes"],
            "env_steps": c["env_steps"],
            "updates": c["updates"],
            "best_eval": state.best,
            "first_traversal_episode": c["first_traversal_episode"],
            "interrupted": interrupted,
            "stop_reason": reason,
            "run_dir": str(self.run.run_dir),
            "wall_time_this_process": wall,
            "mode": "async",
            "updates_per_env_step": c["updates"] / max(c["env_steps"], 1),
            "updates_due": budget.due,
            "actor_wait_s": self.actor_wait,
            "actor_cpu_s": time.thread_time() - self.actor_cpu0,
            "learner_cpu_s": worker.ctl.get("learner_cpu_s"),
            "learner_wait_s": worker.ctl.get("learner_wait_s"),
        }
