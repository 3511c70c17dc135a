"""An SB3 row of the baselines: train one SB3 agent resumably into its folder.

The model, its replay buffer (DQN, SAC) and the row's counters (wall clock, episodes,
sessions) are one file, ``checkpoint.zip``, written atomically (``mjdrive.run_folder``) every
``every_s`` seconds of wall clock at the start of a rollout (when the model has learnt from
every step so far), and when the run stops; a signal (SIGINT, SIGTERM) stops the run at its
next step. ``episodes.csv`` gets one line per finished episode (rows after the checkpoint are
dropped on resume), ``final.zip`` the model at the end of the budget. A resumed row loads the
checkpoint, reseeds the model and its cars from the seed and the env steps, resets the cars
(the episodes in progress are abandoned) and learns the rest of the budget, with SB3's
schedules (DQN's epsilon, SAC's learning rate) continuing where they were.
"""

from __future__ import annotations

import io
import json
import signal
import threading
import time
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from benchmarks.baseline_agents import sb3_kwargs
from benchmarks.pairs import machine_facts
from mjdrive.provenance import code_info, now
from mjdrive.run_folder import CsvWriter, atomic_write_bytes, truncate_csv

if TYPE_CHECKING:
    from benchmarks.baseline_runs import Row

__all__ = ["CHECKPOINT", "EPISODES", "FINAL", "EPISODE_COLUMNS", "train_sb3"]

CHECKPOINT, EPISODES, FINAL = "checkpoint.zip", "episodes.csv", "final.zip"
EPISODE_COLUMNS = [
    "episode",
    "env_steps",
    "return",
    "length",
    "start_arc_length",
    "distance",
    "goal",
    "collision",
    "wall_time",
]


class _StopOnSignals:
    """SIGINT / SIGTERM set :attr:`signum` (the training loop stops at its next step and
    writes a checkpoint) instead of raising mid-update."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict = {}

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def __enter__(self) -> _StopOnSignals:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handle)
        return self

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


def _sb3_env(row: Row, threads: int | None):
    from mjdrive.train.actor_learner.sb3_vec_env import SB3VecEnv
    from stable_baselines3.common.vec_env import VecMonitor

    from mjdrive.vector import TrackVectorEnv

    cars = TrackVectorEnv(
        row.agent.n_envs,
        "dynamic_start",
        row.track,
        num_threads=threads,
        continuous=row.agent.continuous,
    )
    return VecMonitor(SB3VecEnv(cars))


def _save_checkpoint(path: Path, model, state: dict) -> None:
    """The model, its replay buffer (off-policy agents) and ``state``, as one atomic zip."""
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        part = io.BytesIO()
        model.save(part)
        z.writestr("model.zip", part.getvalue())
        if getattr(model, "replay_buffer", None) is not None:
            part = io.BytesIO()
            model.save_replay_buffer(part)
            z.writestr("replay_buffer.pkl", part.getvalue())
        z.writestr("state.json", json.dumps({**state, "env_steps": int(model.num_timesteps)}))
    atomic_write_bytes(path, buf.getvalue())


def _load_checkpoint(path: Path, cls, env, device: str):
    try:
        with zipfile.ZipFile(path) as z:
            state = json.loads(z.read("state.json"))
            model = cls.load(io.BytesIO(z.read("model.zip")), env=env, device=device)
            if "replay_buffer.pkl" in z.namelist():
                model.load_replay_buffer(io.BytesIO(z.read("replay_buffer.pkl")))
    except Exception as exc:  # zipfile, json, pickle and SB3 raise their own types
        raise ValueError(
            f"{path} cannot be read ({type(exc).__name__}: {exc}); delete it to start the row over"
        ) from exc
    return model, state


def _sb3_callback(folder: Path, state: dict, every_s: float, stop: _StopOnSignals):
    from stable_baselines3.common.callbacks import BaseCallback

    class RowCallback(BaseCallback):
        """Logs finished episodes, checkpoints between rollouts, stops on a signal."""

        def _on_training_start(self) -> None:
            self.t0, self.base = time.monotonic(), float(state["wall_time_s"])
            self.last = self.t0
            self.csv = CsvWriter(folder / EPISODES, EPISODE_COLUMNS)

        def wall(self) -> float:
            return self.base + time.monotonic() - self.t0

        def _on_step(self) -> bool:
            infos = self.locals["infos"]
            for i in np.flatnonzero(self.locals["dones"]):
                info, state["episodes"] = infos[i], state["episodes"] + 1
                self.csv.write(
                    {
                        "episode": state["episodes"],
                        "env_steps": self.num_timesteps,
                        "return": info["episode"]["r"],
                        "length": info["episode"]["l"],
                        **{k: info.get(k) for k in EPISODE_COLUMNS[4:8]},
                        "wall_time": self.wall(),
                    }
                )
            return stop.signum is None

        def _on_rollout_start(self) -> None:  # the model has learnt from every step so far
            if time.monotonic() - self.last >= every_s:
                self.checkpoint()

        def checkpoint(self) -> None:
            state["wall_time_s"] = self.wall()
            _save_checkpoint(folder / CHECKPOINT, self.model, state)
            self.last = time.monotonic()

    return RowCallback()


def train_sb3(row: Row, folder: Path, device: str, every_s: float, threads: int | None):
    """Train (or continue) an SB3 row; returns ``(finished, state)``."""
    import stable_baselines3 as sb3
    import torch

    torch.set_num_threads(1)
    cls, env = getattr(sb3, row.agent.algorithm), _sb3_env(row, threads)
    resumed = (folder / CHECKPOINT).is_file()
    if resumed:
        model, state = _load_checkpoint(folder / CHECKPOINT, cls, env, device)
        model.set_random_seed(
            int(
                np.random.SeedSequence([row.seed, model.num_timesteps]).generate_state(1)[0] % 2**31
            )
        )
        model._last_obs = None  # reset the envs: the episodes in progress are abandoned
    else:
        model = cls(
            "MlpPolicy", env, seed=row.seed, device=device, verbose=0, **sb3_kwargs(row.agent)
        )
        state = {"wall_time_s": 0.0, "episodes": 0, "sessions": []}
    truncate_csv(folder / EPISODES, state["episodes"])
    state["from_env_steps"] = int(model.num_timesteps)
    state["sessions"].append(
        {
            "started": now(),
            "from_env_steps": int(model.num_timesteps),
            "machine": machine_facts(),
            "code": code_info(),
        }
    )
    try:
        with _StopOnSignals() as stop:
            if model.num_timesteps < row.steps:
                cb = _sb3_callback(folder, state, every_s, stop)
                model.learn(
                    row.steps - model.num_timesteps, callback=cb, reset_num_timesteps=not resumed
                )
                cb.checkpoint()
                cb.csv.f.close()
        finished = model.num_timesteps >= row.steps and stop.signum is None
        if finished:
            part = io.BytesIO()
            model.save(part)
            atomic_write_bytes(folder / FINAL, part.getvalue())
        return finished, {**state, "env_steps": int(model.num_timesteps)}
    finally:
        env.close()
