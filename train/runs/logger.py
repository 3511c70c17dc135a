"""The run folder's writer: metrics.csv, eval.csv, TensorBoard, config.json, provenance.json,
the progress bar.

File names and columns come from :mod:`mjdrive.run_folder`. On resume the CSV rows past the
checkpoint's episode counter (written after it, before a hard kill) are dropped first and
TensorBoard purges the events past its env step, so the episode column stays 1..N exactly
once. TensorBoard keys follow SB3: ``rollout/``, ``train/``, ``eval/`` (and ``async/`` for
the actor-learner), x axis = env steps.

The mjdrive task's metrics.csv has the fixed :data:`~mjdrive.run_folder.METRICS_COLUMNS`; a run
on another env (``--env-id``) logs what that env's ``info`` reports (:func:`gym_metrics_row`),
with the columns of its first episode.
"""

from __future__ import annotations

import csv
import math
import numbers
import sys
import time
from collections import deque
from pathlib import Path

import numpy as np
from mjdrive.train.actor_learner.actor import Episode
from mjdrive.train.config import TrainConfig

from mjdrive import run_folder
from mjdrive.provenance import code_info, machine_info, now
from mjdrive.rules import TERMS
from mjdrive.run_folder import (
    EVAL_COLUMNS,
    EVAL_PRIORITY_COLUMNS,
    EVAL_STARTS_COLUMNS,
    EVAL_TEST_COLUMNS,
    GYM_EVAL_COLUMNS,
    GYM_METRICS_HEAD,
    GYM_METRICS_TAIL,
    METRICS_COLUMNS,
    CsvWriter,
    truncate_csv,
    write_json,
)

__all__ = ["RunLogger", "gym_metrics_row"]


def _numeric(v) -> bool:
    return isinstance(v, (numbers.Number, np.number, np.bool_)) and np.ndim(v) == 0


def gym_metrics_row(ep: Episode, episode: int, env_steps: int, wall: float) -> dict:
    """The metrics.csv row of an episode on any Gymnasium env: counters, return, length, the
    env's reward terms (``r_*`` info keys summed over the episode), every other numeric
    scalar of its last ``info``, epsilon and wall time."""
    row: dict = {"episode": episode, "env_steps": env_steps, "return": float(ep.ret)}
    row["length"] = int(ep.length)
    fixed = set(GYM_METRICS_HEAD) | set(GYM_METRICS_TAIL)
    row.update({k: v for k, v in ep.terms.items() if k not in fixed})
    for k, v in ep.info.items():
        if k not in fixed and k not in row and _numeric(v):
            row[k] = v.item() if isinstance(v, np.generic) else v
    row.update(epsilon=float(ep.epsilon), wall_time=wall)
    return row


class RunLogger:
    """Writes one run folder.

    Args:
        run_dir: the run folder (created).
        cfg: the run's configuration (saved as config.json).
        resume_from: the checkpoint's counters when resuming (CSV rows past its episode
            count are dropped, TensorBoard events past its env step purged), else ``None``.

    Raises:
        ValueError: a resumed CSV has other columns than this run writes (config.json is
            left as it was).
    """

    def __init__(self, run_dir: Path, cfg: TrainConfig, resume_from: dict | None = None) -> None:
        self.run_dir, self.cfg = Path(run_dir), cfg
        if resume_from is not None:
            truncate_csv(self.run_dir / run_folder.METRICS, resume_from["episodes"])
            truncate_csv(self.run_dir / run_folder.EVAL, resume_from["episodes"])
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.gym = bool(cfg.env_id)
        """Another Gymnasium env than mjdrive's: metrics.csv columns from its info."""
        # the CSVs first: a resume they refuse (changed columns) must not rewrite config.json
        self.metrics: CsvWriter | None = None
        if not self.gym:
            self.metrics = CsvWriter(self.run_dir / run_folder.METRICS, METRICS_COLUMNS)
        elif (header := _header(self.run_dir / run_folder.METRICS)) is not None:
            self.metrics = CsvWriter(self.run_dir / run_folder.METRICS, header)
        starts = cfg.eval_every > 0 and cfg.eval_starts > 0
        test = cfg.eval_every > 0 and cfg.eval_test_tracks > 0
        eval_columns = GYM_EVAL_COLUMNS if self.gym else EVAL_COLUMNS
        eval_columns = (
            eval_columns
            + (EVAL_STARTS_COLUMNS if starts else [])
            + (EVAL_PRIORITY_COLUMNS if cfg.start_priority > 0 else [])
            + (EVAL_TEST_COLUMNS if test else [])
        )
        self.evals = CsvWriter(self.run_dir / run_folder.EVAL, eval_columns)
        write_json(self.run_dir / run_folder.CONFIG, cfg.to_dict())
        run_folder.append_provenance(
            self.run_dir,
            {
                "time": now(),
                "resumed_at_env_step": None if resume_from is None else resume_from["env_steps"],
                "argv": list(sys.argv),
                "code": code_info(),
                "machine": machine_info(),
            },
            fresh=resume_from is None,
        )
        self.tb = None
        if cfg.tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            # purge_step drops the events written after the checkpoint we resume from (those
            # past its env step; all of them on a fresh start, which may follow a start that
            # died before its first checkpoint)
            self.tb = SummaryWriter(
                str(self.run_dir / run_folder.TENSORBOARD),
                purge_step=resume_from["env_steps"] + 1 if resume_from is not None else 0,
            )
        from tqdm.auto import tqdm

        start = resume_from["episodes"] if resume_from is not None else 0
        self.bar = tqdm(
            total=cfg.max_episodes or None,
            initial=start,
            unit="ep",
            disable=not cfg.progress,
            dynamic_ncols=True,
            desc=self.run_dir.name,
        )
        self.recent: deque = deque(maxlen=100)
        self._last_bar = 0.0
        self._bar_steps = resume_from["env_steps"] if resume_from is not None else 0
        self._bar_t = time.perf_counter()

    def scalar(self, tag: str, value: float, step: int) -> None:
        """One TensorBoard scalar (no-op with ``--no-tensorboard``)."""
        if self.tb is not None:
            self.tb.add_scalar(tag, value, step)

    def episode(self, ep: Episode, episode: int, env_steps: int, wall: float) -> dict:
        """metrics.csv row and ``rollout/`` scalars of finished episode number ``episode``."""
        if self.gym:
            return self._gym_episode(ep, episode, env_steps, wall)
        info = ep.info
        row = {
            "episode": episode,
            "env_steps": env_steps,
            "start_arc_length": float(info.get("start_arc_length", math.nan)),
            "distance": float(info.get("distance", math.nan)),
            "checkpoints": int(info.get("checkpoints_passed", 0)),
            "collision": bool(info.get("collision", False)),
            "goal": bool(info.get("goal", False)),
            "return": float(ep.ret),
            **{name: ep.terms.get(name, 0.0) for name in TERMS},
            "sim_time": float(info.get("sim_time", math.nan)),
            "epsilon": float(ep.epsilon),
            "wall_time": wall,
        }
        assert self.metrics is not None
        self.metrics.write(row)
        self.recent.append(row["distance"])
        if self.tb is not None:
            for tag, value in (
                ("ep_distance", row["distance"]),
                ("ep_return", row["return"]),
                ("ep_len", float(ep.length)),
                ("start_arc_length", row["start_arc_length"]),
                ("exploration_rate", row["epsilon"]),
            ):
                self.tb.add_scalar(f"rollout/{tag}", value, env_steps)
        self.bar.update(1)
        return row

    def _gym_episode(self, ep: Episode, episode: int, env_steps: int, wall: float) -> dict:
        """:meth:`episode` on another Gymnasium env: :func:`gym_metrics_row`; the first
        episode's row fixes the columns (a later key is left out, a missing one empty)."""
        row = gym_metrics_row(ep, episode, env_steps, wall)
        if self.metrics is None:
            self.metrics = CsvWriter(self.run_dir / run_folder.METRICS, list(row))
        self.metrics.write({c: row.get(c, "") for c in self.metrics.columns})
        self.recent.append(row["return"])
        if self.tb is not None:
            for tag, value in (
                ("ep_return", row["return"]),
                ("ep_len", float(ep.length)),
                ("exploration_rate", row["epsilon"]),
            ):
                self.tb.add_scalar(f"rollout/{tag}", value, env_steps)
        self.bar.update(1)
        return row

    def train_stats(self, stats: dict | None, updates: int, lr: float, env_steps: int) -> None:
        """``train/`` scalars: mean loss and Q since the last call, update count, lr."""
        if self.tb is None or not stats:
            return
        self.tb.add_scalar("train/loss", stats["loss"], env_steps)
        self.tb.add_scalar("train/q_mean", stats["q_mean"], env_steps)
        self.tb.add_scalar("train/n_updates", updates, env_steps)
        self.tb.add_scalar("train/learning_rate", lr, env_steps)

    def evaluation(self, s: dict, episode: int, env_steps: int, wall: float) -> None:
        """eval.csv row and ``eval/`` scalars of one evaluation summary ``s``."""
        self.evals.write({"episode": episode, "env_steps": env_steps, **s, "wall_time": wall})
        if self.tb is None:
            return
        if "distance" not in s:  # another Gymnasium env: return and length only
            self.tb.add_scalar("eval/return", s["return"], env_steps)
            self.tb.add_scalar("eval/length", s["length"], env_steps)
            return
        for key in (*EVAL_STARTS_COLUMNS, *EVAL_TEST_COLUMNS):
            if key in s:
                self.tb.add_scalar(f"eval/{key}", s[key], env_steps)
        self.tb.add_scalar("eval/distance", s["distance"], env_steps)
        self.tb.add_scalar("eval/completed", float(s["completed"]), env_steps)
        self.tb.add_scalar("eval/return", s["return"], env_steps)
        if s["completed"]:
            self.tb.add_scalar("eval/completion_time_min", s["completion_time_min"], env_steps)

    def progress(self, eps: float, best: dict | None, env_steps: int, **extra) -> None:
        """Refresh the progress bar's postfix (at most twice a second)."""
        now = time.perf_counter()
        if self.bar.disable or now - self._last_bar <= 0.5:
            return
        sps = (env_steps - self._bar_steps) / max(now - self._bar_t, 1e-9)
        key = "return" if self.gym else "distance"
        recent = f"{np.mean(self.recent) if self.recent else 0.0:.1f}"
        self.bar.set_postfix(
            eps=f"{eps:.3f}",
            **{"ret" if self.gym else "dist": recent},
            best=f"{best[key]:.1f}" if best else "-",
            sps=f"{sps:.0f}",
            **extra,
            refresh=False,
        )
        self._last_bar, self._bar_steps, self._bar_t = now, env_steps, now

    def write_json(self, name: str, obj: dict) -> None:
        """Atomically write ``<run_dir>/<name>`` as JSON."""
        write_json(self.run_dir / name, obj)

    def flush(self) -> None:
        """Everything logged so far to disk (called before every checkpoint): the CSV rows
        fsync'ed, TensorBoard flushed. A checkpoint then never counts a row that a kill or a
        power cut could still take back."""
        if self.metrics is not None:
            self.metrics.sync()
        self.evals.sync()
        if self.tb is not None:
            self.tb.flush()

    def close(self) -> None:
        """Close the bar, the CSVs and TensorBoard."""
        self.bar.close()
        if self.metrics is not None:
            self.metrics.close()
        self.evals.close()
        if self.tb is not None:
            self.tb.flush()
            self.tb.close()


def _header(path: Path) -> list[str] | None:
    """The header of an existing, non-empty CSV, else ``None``."""
    if not path.is_file() or path.stat().st_size == 0:
        return None
    with open(path, newline="", encoding="utf-8") as f:
        return next(csv.reader(f), None)
