"""What both training loops share about one run: counters, stop criteria, signals, checkpoints.

:class:`RunState` holds the counters that go into every checkpoint and the best evaluation;
:func:`stop_reason` is the list of stop criteria; :class:`StopSignals` turns SIGINT / SIGTERM
into a flag the loops check once per step; :class:`Checkpointer` is the one place that
decides when ``checkpoint.pt`` is written (the loops call :meth:`Checkpointer.maybe` after
every episode end and once per vector step, and :meth:`Checkpointer.save` at the end); its
:class:`~mjdrive.train.runs.checkpoint.CheckpointSchedule` says when one is due.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from pathlib import Path

from mjdrive.train.agent.schedules import EpsilonSchedule
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import CheckpointSchedule, save_checkpoint

__all__ = ["RunState", "StopSignals", "Checkpointer", "LearnerDied", "stop_reason", "new_counters"]


class LearnerDied(RuntimeError):
    """The actor-learner's learner process or thread stopped; a checkpoint was written."""


def new_counters() -> dict:
    """The counters of a fresh run (saved in every checkpoint under ``counters``)."""
    return {
        "episodes": 0,
        "env_steps": 0,
        "updates": 0,
        "update_pending": 0,  # env steps since the last training round (UpdateBudget.pending)
        "wall_time": 0.0,
        "first_traversal_episode": None,
        "fine_tune_from": None,
    }


class RunState:
    """Counters, best evaluation, epsilon schedule and wall clock of one run.

    Args:
        cfg: the run's configuration.
    """

    def __init__(self, cfg: TrainConfig) -> None:
        self.cfg = cfg
        self.counters = new_counters()
        self.best: dict | None = None  # best eval summary (+ "episode", "env_steps")
        self.sched = EpsilonSchedule(
            cfg.exploration_episodes,
            cfg.eps_k_max,
            cfg.eps_power,
            cfg.eps_start,
            cfg.eps_min,
            cfg.fine_tune_eps if cfg.fine_tune_eps >= 0 else None,
        )
        self.t_start = time.perf_counter()
        self.wall0 = 0.0

    def restore(self, ckpt: dict) -> None:
        """Counters, best eval and fine-tune phase of a checkpoint; the wall clock goes on."""
        self.counters.update(ckpt["counters"])
        self.best = ckpt.get("best")
        c = self.counters
        if c["fine_tune_from"] is None and c["first_traversal_episode"] is not None:
            # traversed under a run without a fine-tuning epsilon, resumed with one
            # (--resume ... --fine-tune-eps E): the phase starts with the next episode
            if self.sched.fine_tune_eps is not None:
                c["fine_tune_from"] = c["episodes"] + 1
        self.sched.fine_tune_from = c["fine_tune_from"]

    def start_clock(self) -> None:
        """Wall time is cumulative over resumes; this process's share starts now."""
        self.t_start = time.perf_counter()
        self.wall0 = float(self.counters["wall_time"])

    def wall(self) -> float:
        """Seconds of wall time of the run so far, over all its processes."""
        return self.wall0 + time.perf_counter() - self.t_start

    def elapsed(self) -> float:
        """Seconds of wall time of this process."""
        return time.perf_counter() - self.t_start

    def eps_now(self) -> float:
        """Epsilon of the next episode (or step, with ``--eps-unit step``)."""
        c = self.counters
        k = (c["episodes"] if self.cfg.eps_unit == "episode" else c["env_steps"]) + 1
        return self.sched(k)

    def note_traversal(self, completed: bool, episode: int) -> None:
        """After an evaluation at ``episode``: the first full traversal starts fine-tuning."""
        c = self.counters
        if completed and c["first_traversal_episode"] is None:
            c["first_traversal_episode"] = episode
            if self.sched.fine_tune_eps is not None:
                c["fine_tune_from"] = self.sched.fine_tune_from = episode + 1


def stop_reason(cfg: TrainConfig, c: dict, elapsed: float) -> str | None:
    """The stop criterion met by counters ``c`` after ``elapsed`` s of this process, if any."""
    if cfg.max_episodes and c["episodes"] >= cfg.max_episodes:
        return "max_episodes"
    if cfg.max_env_steps and c["env_steps"] >= cfg.max_env_steps:
        return "max_env_steps"
    if cfg.max_wall_time and elapsed >= cfg.max_wall_time:
        return "max_wall_time"
    ft = c["first_traversal_episode"]
    if (
        cfg.fine_tune_episodes >= 0
        and ft is not None
        and c["episodes"] >= ft + cfg.fine_tune_episodes
    ):
        return "fine_tune_episodes"
    return None


class StopSignals:
    """SIGINT / SIGTERM -> :attr:`signum`, checked by the loop (final checkpoint, exit 130)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict = {}

    def __enter__(self) -> StopSignals:
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:  # not the main thread: no handlers
                pass
        return self

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def reason(self) -> str | None:
        """``"signal SIGINT"`` / ``"signal SIGTERM"`` once one arrived, else ``None``."""
        return None if self.signum is None else f"signal {signal.Signals(self.signum).name}"

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


class Checkpointer:
    """Writes ``checkpoint.pt``: every ``checkpoint_every`` episodes or
    ``checkpoint_every_seconds`` of wall time, whichever comes first, and at the end.

    Args:
        path: the checkpoint file.
        cfg: the run's configuration.
        state: the run's counters (``wall_time`` is stamped before each write).
        payload: builds the checkpoint dict at the moment of writing.
        logs: flushed before each write (``flush()``), so that the logs on disk reach at
            least as far as the checkpoint counts (a resume trims what lies beyond).
    """

    def __init__(
        self,
        path: Path,
        cfg: TrainConfig,
        state: RunState,
        payload: Callable[[], dict],
        logs=None,
    ) -> None:
        self.path, self.cfg, self.state, self.payload = Path(path), cfg, state, payload
        self.logs = logs
        self.schedule = CheckpointSchedule(
            cfg.checkpoint_every, cfg.checkpoint_every_seconds, episodes=state.counters["episodes"]
        )

    def maybe(self, *, episode_end: bool) -> bool:
        """Write a checkpoint if one is due now; returns whether it wrote one.

        The loops call it after every episode end and once per vector step; only the
        once-per-step call, after all the episodes that ended in the step were logged, writes
        one, so that a checkpoint at env step S counts every row and event logged at S (a
        resume keeps the TensorBoard events up to S and purges the rest).

        Args:
            episode_end: the call follows an episode end (``counters["episodes"]`` just
                went up): never writes; ``False``: the once-per-step call.
        """
        due = not episode_end and self.schedule.due(self.state.counters["episodes"])
        if due:
            self.save()
        return due

    def save(self) -> None:
        """Write a checkpoint now (the end of a run, a stop, a failure)."""
        self.state.counters["wall_time"] = self.state.wall()
        payload = self.payload()
        if self.logs is not None:
            self.logs.flush()
        save_checkpoint(self.path, payload)  # an OSError (disk full) names the file
        self.schedule.saved(self.state.counters["episodes"])
