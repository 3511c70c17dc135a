"""The synchronous trainer: env steps and gradient updates alternate in one thread.

The reference loop (``--mode sync``), read top to bottom like CleanRL's ``dqn.py``: act
epsilon-greedily in every env, store the transitions, do the updates the update-to-data ratio
allows, then handle each finished episode (log, evaluate, stop checks, checkpoint). A seed
repeats a run exactly (on one CPU model), and a resumed run restores every random state.
"""

from __future__ import annotations

from mjdrive.train.actor_learner.envs import EnvFn
from mjdrive.train.agent.learner import UpdateBudget
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.build import build_run, checkpoint_payload
from mjdrive.train.runs.session import Checkpointer, StopSignals, stop_reason

__all__ = ["train_sync"]


def train_sync(cfg: TrainConfig, *, resume: bool, env_fn: EnvFn | None) -> dict:
    """Train with the synchronous loop; see :func:`mjdrive.train.dqn.train`."""
    run = build_run(cfg, resume=resume, env_fn=env_fn)
    actor, learner, replay, state = run.actor, run.learner, run.replay, run.state
    evaluator, logger, c = run.evaluator, run.logger, run.state.counters
    budget = UpdateBudget(cfg, due=learner.updates, pending=c["update_pending"])
    c.pop("updates_due", None)  # an actor-learner's count; here updates are never behind
    ckpt = Checkpointer(
        run.ckpt_path,
        cfg,
        state,
        lambda: checkpoint_payload(run, learner.state_dict(), replay.rng.bit_generator.state),
        logs=logger,
    )

    state.start_clock()
    actor.reset(state.eps_now())
    reason = None
    try:
        with StopSignals() as stop:
            while reason is None:
                # act: epsilon-greedy in every env, transitions into the replay
                finished = actor.step()
                c["env_steps"] += actor.n
                # learn: gradient_steps updates every train_freq env steps
                for _ in range(budget.add(actor.n, c["env_steps"], len(replay))):
                    learner.update(
                        replay.sample(cfg.batch_size),
                        c["env_steps"],
                        fine_tune=c["first_traversal_episode"] is not None,
                    )
                c["updates"] = learner.updates
                c["update_pending"] = budget.pending
                # episode ends: log, evaluate, stop checks, checkpoint
                for ep in finished:
                    if reason is not None:
                        break
                    c["episodes"] += 1
                    logger.episode(ep, c["episodes"], c["env_steps"], state.wall())
                    logger.train_stats(
                        learner.take_stats(), learner.updates, learner.lr, c["env_steps"]
                    )
                    if evaluator.due(c["episodes"]):
                        policy = learner.policy_net
                        s, results = evaluator.evaluate(policy, run.device, c["episodes"])
                        evaluator.record(s, results, state, logger, policy.state_dict())
                    reason = stop_reason(cfg, c, state.elapsed())
                    if reason is None:
                        ckpt.maybe(episode_end=True)
                    actor.ep_eps[ep.env] = state.eps_now()  # the epsilon of the new episode
                reason = reason or stop_reason(cfg, c, state.elapsed()) or stop.reason()
                if reason is None:
                    ckpt.maybe(episode_end=False)
                logger.progress(state.eps_now(), state.best, c["env_steps"])
            ckpt.save()
            wall = state.elapsed()  # training ends here; closing the envs is teardown
    finally:
        run.close()
    return {
        "episodes": c["episodes"],
        "env_steps": c["env_steps"],
        "updates": c["updates"],
        "best_eval": state.best,
        "first_traversal_episode": c["first_traversal_episode"],
        "interrupted": stop.signum,
        "stop_reason": reason,
        "run_dir": str(run.run_dir),
        "wall_time_this_process": wall,
        "mode": "sync",
        "updates_per_env_step": c["updates"] / max(c["env_steps"], 1),
    }
