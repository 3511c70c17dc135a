"""Checkpoint save / load with clear errors.

A checkpoint is a ``torch.save`` dict loaded back with ``weights_only=True`` (no arbitrary
code runs when a shared checkpoint is opened); numpy arrays inside it are stored as tensors and
converted back on load. Every write goes through :func:`mjdrive.run_folder.atomic_write_bytes`
(a temporary file in the destination folder, fsync'ed and then ``os.replace``'d over the
target), so a crash never leaves a half-written ``checkpoint.pt`` or ``best.pt`` behind.

:class:`CheckpointSchedule` says when the trainer writes ``checkpoint.pt`` (every N episodes
or T seconds, whichever comes first), which bounds the work a hard kill can lose;
:func:`prepare_run_folder` checks a run folder against ``--resume`` before training.
"""

from __future__ import annotations

import io
import os
import random
import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mjdrive.run_folder import (
    CHECKPOINT,
    CONFIG,
    EVAL,
    METRICS,
    atomic_write_bytes,
    truncate_csv,
)

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointError",
    "CheckpointSchedule",
    "prepare_run_folder",
    "save_checkpoint",
    "load_checkpoint",
    "check_compatible",
    "rng_state",
    "set_rng_state",
]

#: bumped when the checkpoint layout changes incompatibly.
CHECKPOINT_FORMAT = 1


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable, or does not match this run."""


class CheckpointSchedule:
    """When to write ``checkpoint.pt``: once ``every_episodes`` episodes have ended or
    ``every_seconds`` of wall time have passed since the last checkpoint, whichever comes
    first. A hard kill then loses at most that much work (the resume drops what came after).

    Args:
        every_episodes: episodes between checkpoints (> 0).
        every_seconds: seconds between checkpoints; 0 disables the time trigger.
        episodes: the episode counter at the last checkpoint (that of a resumed one, or 0).
        now: the clock reading at the last checkpoint (default: now).
        clock: the clock, monotonic seconds (tests pass a fake one).
    """

    def __init__(
        self,
        every_episodes: int,
        every_seconds: float = 0.0,
        *,
        episodes: int = 0,
        now: float | None = None,
        clock=time.monotonic,
    ) -> None:
        if every_episodes <= 0:
            raise ValueError(f"every_episodes must be > 0, got {every_episodes!r}")
        if not (every_seconds >= 0 and every_seconds < float("inf")):
            raise ValueError(f"every_seconds must be >= 0 (0: off), got {every_seconds!r}")
        self.every_episodes = int(every_episodes)
        self.every_seconds = float(every_seconds)
        self.clock = clock
        self.last_episodes = int(episodes)
        self.last_time = clock() if now is None else float(now)

    def due(self, episodes: int, now: float | None = None) -> bool:
        """Whether a checkpoint is due at this episode count and clock reading."""
        if episodes - self.last_episodes >= self.every_episodes:
            return True
        if self.every_seconds <= 0:
            return False
        now = self.clock() if now is None else now
        return now - self.last_time >= self.every_seconds

    def saved(self, episodes: int, now: float | None = None) -> None:
        """Record that a checkpoint at ``episodes`` was just written."""
        self.last_episodes = int(episodes)
        self.last_time = self.clock() if now is None else float(now)


def prepare_run_folder(run_dir: str | os.PathLike, resume: bool) -> bool:
    """Check a run folder before training; returns whether to load its ``checkpoint.pt``.

    A run that died before its first checkpoint (in its first ``--checkpoint-every-seconds``)
    has nothing to continue: ``--resume`` then starts it over from episode 0, and a fresh
    start reuses the folder; either way the rows it left are dropped, so the CSVs hold
    one run. Call it while holding the run lock (it may rewrite the CSVs).

    Args:
        run_dir: the run folder.
        resume: ``--resume`` was given.

    Returns:
        True: resume from ``checkpoint.pt``; False: start at episode 0.

    Raises:
        CheckpointError: ``resume`` on a folder with neither checkpoint.pt nor config.json.
        ValueError: a fresh start on a folder that holds a run (a checkpoint.pt).
    """
    run_dir = Path(run_dir)
    ckpt = run_dir / CHECKPOINT
    if ckpt.is_file():
        if not resume:
            raise ValueError(
                f"run folder {run_dir} already holds a run (checkpoint.pt); "
                f"continue it with --resume {run_dir} or choose another --name"
            )
        return True
    if resume and not (run_dir / CONFIG).is_file():
        raise CheckpointError(
            f"cannot resume: {ckpt} does not exist; start a fresh run "
            "(drop --resume) or pass the right run folder"
        )
    truncate_csv(run_dir / METRICS, 0)
    truncate_csv(run_dir / EVAL, 0)
    if resume:
        warnings.warn(
            f"{run_dir} has no checkpoint.pt yet (the run stopped before its first "
            "checkpoint): starting it over from episode 0",
            RuntimeWarning,
            stacklevel=2,
        )
    return False


def _to_storable(obj: Any) -> Any:
    """Recursively turn numpy arrays / scalars into tensors (``weights_only``-loadable)."""
    if isinstance(obj, np.ndarray):
        dtype = str(obj.dtype)
        arr = obj.astype(np.int64) if obj.dtype in (np.uint32, np.uint64, np.uint16) else obj
        return {"__ndarray__": torch.from_numpy(np.ascontiguousarray(arr)), "dtype": dtype}
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, dict):
        return {k: _to_storable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        out = [_to_storable(v) for v in obj]
        return out if isinstance(obj, list) else {"__tuple__": out}
    return obj


def _from_storable(obj: Any) -> Any:
    if isinstance(obj, dict):
        if "__ndarray__" in obj:
            return obj["__ndarray__"].numpy().astype(obj["dtype"])
        if "__tuple__" in obj:
            return tuple(_from_storable(v) for v in obj["__tuple__"])
        return {k: _from_storable(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_from_storable(v) for v in obj]
    return obj


def save_checkpoint(path: str | os.PathLike, payload: dict) -> None:
    """Atomically save ``payload`` (a dict; torch state_dicts and numpy arrays allowed).

    ``format`` is added. Tensors are moved to CPU so a CUDA checkpoint loads anywhere.
    """
    payload = {"format": CHECKPOINT_FORMAT, **payload}
    buf = io.BytesIO()
    torch.save(_to_storable(_cpu(payload)), buf)
    atomic_write_bytes(path, buf.getvalue())


def _cpu(obj: Any) -> Any:
    if isinstance(obj, torch.Tensor):
        return obj.detach().cpu()
    if isinstance(obj, dict):
        return {k: _cpu(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(_cpu(v) for v in obj)
    return obj


def load_checkpoint(path: str | os.PathLike) -> dict:
    """Load a checkpoint written by :func:`save_checkpoint`.

    Raises:
        CheckpointError: the file is missing, truncated / corrupt, not a mjdrive checkpoint,
            or of another format version; the message names the file and what to do.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(
            f"checkpoint {path} does not exist; pass a run folder that contains checkpoint.pt "
            "(or a .pt file written by mjdrive-train)"
        )
    try:
        raw = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # truncated zip, bad pickle, ...
        raise CheckpointError(
            f"checkpoint {path} is corrupt or truncated ({type(exc).__name__}: {exc}); "
            "delete it and resume from an intact copy (e.g. best.pt for the weights), "
            "or start a fresh run"
        ) from exc
    if not isinstance(raw, dict) or "format" not in raw or "q_net" not in raw:
        raise CheckpointError(
            f"{path} is not a mjdrive.train checkpoint (no 'format'/'q_net' entries); "
            "pass a checkpoint.pt or best.pt written by mjdrive-train"
        )
    if raw["format"] != CHECKPOINT_FORMAT:
        raise CheckpointError(
            f"checkpoint {path} has format {raw['format']}, this mjdrive reads format "
            f"{CHECKPOINT_FORMAT}; use the mjdrive version that wrote it or retrain"
        )
    return _from_storable(raw)


def check_compatible(
    path: str | os.PathLike, ckpt: dict, *, obs_dim: int, n_actions: int, hidden
) -> None:
    """Raise :class:`CheckpointError` if ``ckpt`` was made for other dims / widths."""
    want = {
        "obs_dim": int(obs_dim),
        "n_actions": int(n_actions),
        "hidden": [int(h) for h in hidden],
    }
    got = {
        "obs_dim": ckpt.get("obs_dim"),
        "n_actions": ckpt.get("n_actions"),
        "hidden": list(ckpt.get("hidden") or []),
    }
    bad = [k for k in want if want[k] != got[k]]
    if bad:
        details = ", ".join(f"{k}: checkpoint {got[k]} vs run {want[k]}" for k in bad)
        raise CheckpointError(
            f"checkpoint {path} does not match this run ({details}); resume with the same "
            "--hidden and environment (obs/action spaces) it was trained with, or start a "
            "fresh run under another --name"
        )


def rng_state(envs_random: list | None = None) -> dict:
    """Python, numpy (legacy global), and torch (CPU + CUDA) RNG states."""
    state = {
        "python": random.getstate(),
        "numpy": np.random.get_state(),
        "torch": torch.get_rng_state(),
    }
    if torch.cuda.is_available():
        state["torch_cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Inverse of :func:`rng_state`."""
    random.setstate(_tuplify(state["python"]))
    np.random.set_state(state["numpy"])
    torch.set_rng_state(state["torch"])
    if "torch_cuda" in state and torch.cuda.is_available():
        try:
            torch.cuda.set_rng_state_all(state["torch_cuda"])
        except RuntimeError:  # different number of GPUs
            pass


def _tuplify(x):
    if isinstance(x, (list, tuple)):
        return tuple(_tuplify(v) for v in x)
    return x
