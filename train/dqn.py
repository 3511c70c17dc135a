"""DQN on the mjdrive track: ``train(cfg)`` and the ``mjdrive-train`` CLI.

``train`` dispatches on ``--mode``: the synchronous loop (:mod:`.loop_sync`, the reference)
or the actor-learner (:mod:`.loop_async`). Both are built from the same parts: the
:class:`~mjdrive.train.agent.learner.Learner` (networks, optimiser, the eq. 1 update), the
:class:`~mjdrive.train.actor_learner.actor.Actor` (epsilon-greedy steps of a vector env into
the replay, eq. 9), the :class:`~mjdrive.train.policies.training_eval.Evaluator` (greedy
evaluations, best.pt) and the
:class:`~mjdrive.train.runs.logger.RunLogger` (the run folder).

Exit codes of ``mjdrive-train``: 0 finished (a stop criterion was met), 130 interrupted by
SIGINT or SIGTERM after a final checkpoint was written (resume with ``--resume``), or by a
Ctrl-C while the run was being set up or closed (the message says how to go on), 2 bad
configuration, unusable checkpoint, or a run folder in use by another trainer (run_lock.py),
3 a write to the run folder failed (disk full, read-only folder; the message names the file):
the last checkpoint is intact, resume with ``--resume`` once the cause is fixed, 4 the async
learner died (a checkpoint was written; the message says why).

A hard kill (SIGKILL, the OOM killer, a lost node) loses at most the work since the last
checkpoint (``--checkpoint-every`` episodes or ``--checkpoint-every-seconds``, whichever first);
``--resume`` drops the CSV rows and TensorBoard events written after it.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mjdrive.train.actor_learner.envs import EnvFn, check_env
from mjdrive.train.config import TrainConfig, parse_args
from mjdrive.train.runs.checkpoint import CheckpointError, prepare_run_folder
from mjdrive.train.runs.lock import RunLock
from mjdrive.train.runs.session import LearnerDied

from mjdrive.run_folder import CONFIG, remove_stale_temp_files

__all__ = ["train", "main", "LearnerDied"]


def train(cfg: TrainConfig, *, resume: bool = False, env_fn: EnvFn | None = None) -> dict:
    """Train a DQN as configured; write the run folder ``cfg.run_dir()``.

    Args:
        cfg: the configuration (validated here); ``cfg.mode`` picks the loop.
        resume: continue from ``<run_dir>/checkpoint.pt`` instead of starting fresh.
        env_fn: ``env_fn(start, seed) -> env`` override (tests, other envs; training then
            steps a ``SyncVectorEnv`` of them). The default trains on a
            ``mjdrive.vector.TrackVectorEnv`` of ``cfg.track`` with ``cfg.task_kwargs`` and
            ``cfg.environment_kwargs``, and evaluates on single mjdrive envs. Evaluation envs
            are made with ``start="fixed"`` (and ``"dynamic"`` for ``--eval-starts``).

    Returns:
        Summary dict: ``episodes, env_steps, updates, best_eval, first_traversal_episode,
        interrupted (signal number or None), stop_reason, run_dir, mode,
        updates_per_env_step``.

    Raises:
        ValueError: bad config; the run folder already holds a run and ``resume`` is False.
        CheckpointError: the checkpoint to resume is corrupt or does not match.
        LearnerDied: ``--mode async`` and the learner process or thread died (a checkpoint
            was written first).
        RunLockedError: another trainer holds the run folder (a ValueError).
        OSError: a write to the run folder failed (its ``filename`` names the file); the
            checkpoint written before is intact.
    """
    cfg.validate()
    if cfg.env_id and env_fn is None:
        check_env(cfg.env_id, cfg.env_kwargs)  # before the run folder exists
    run_dir = Path(cfg.run_dir())
    if resume and not run_dir.is_dir():
        raise CheckpointError(
            f"cannot resume: {run_dir} does not exist; start a fresh run "
            "(drop --resume) or pass the right run folder"
        )
    with RunLock(run_dir):  # one trainer per run folder; the kernel frees it if we die
        remove_stale_temp_files(run_dir)  # left by a process killed mid-write
        resume = prepare_run_folder(run_dir, resume)  # False: no checkpoint yet, start over
        if cfg.mode == "async":
            from mjdrive.train.actor_learner.loop_async import train_async

            return train_async(cfg, resume=resume, env_fn=env_fn)
        from mjdrive.train.actor_learner.loop_sync import train_sync

        return train_sync(cfg, resume=resume, env_fn=env_fn)


def _best_text(best: dict | None) -> str:
    """The best evaluation in words: distance and traversal (mjdrive) or the return."""
    if not best:
        return "none"
    if "distance" not in best:  # another Gymnasium env
        return f"return {best['return']:.1f} (episode {best['episode']})"
    done = f", traversal in {best['completion_time_min']:.2f} min" if best["completed"] else ""
    return f"{best['distance']:.1f} m (episode {best['episode']}{done})"


def _setup_resume_hint(cfg: TrainConfig | None) -> str:
    """What a Ctrl-C before the training loop (building the envs, starting the learner) or
    after it (closing) left, and how to go on: the loop itself stops at a checkpoint."""
    if cfg is None:
        return "before the run was set up; nothing was written"
    run_dir = Path(cfg.run_dir())
    if (run_dir / CONFIG).is_file():
        return (
            f"while the run was starting or closing; {run_dir} holds nothing after its last "
            f"checkpoint (if any); go on with: mjdrive-train --resume {run_dir}"
        )
    return "while the run was starting; nothing was written; rerun the same command"


def main(argv: list[str] | None = None) -> int:
    """``mjdrive-train``: parse the CLI, train, return the exit code (0, 130, 2, 3 or 4)."""
    cfg = None
    try:
        cfg, resume, _ = parse_args(argv)
        result = train(cfg, resume=resume is not None)
    except (ValueError, CheckpointError) as exc:
        print(f"mjdrive-train: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # disk full, read-only folder: atomic writes left the old files
        if cfg is None:
            raise
        run_dir = cfg.run_dir()
        print(
            f"mjdrive-train: error: could not write {exc.filename or 'to ' + run_dir}: "
            f"{exc.strerror or exc}. The run stopped; its last checkpoint.pt and the rows it "
            f"counts are intact. Free disk space or make {run_dir} writable, then resume "
            f"with: mjdrive-train --resume {run_dir}",
            file=sys.stderr,
        )
        return 3
    except LearnerDied as exc:
        print(f"mjdrive-train: error: {exc}", file=sys.stderr)
        return 4
    except KeyboardInterrupt:  # outside the loop's StopSignals: setting up or closing
        print(f"mjdrive-train: interrupted {_setup_resume_hint(cfg)}", file=sys.stderr)
        return 130
    print(
        f"run {result['run_dir']}: stopped ({result['stop_reason']}) after "
        f"{result['episodes']} episodes, {result['env_steps']} env steps, "
        f"{result['updates']} updates ({result['updates_per_env_step']:.3f} per env step, "
        f"{result['mode']} mode); best eval " + _best_text(result["best_eval"])
    )
    if result["interrupted"] is not None:
        print(f"interrupted; resume with: mjdrive-train --resume {result['run_dir']}")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
