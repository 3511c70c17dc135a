"""Atomic file writes and checkpoint save / load with clear errors.

A checkpoint is a ``torch.save`` dict loaded back with ``weights_only=True`` (no arbitrary
code runs when a shared checkpoint is opened); numpy arrays inside it are stored as tensors and
converted back on load. Every write goes to a temporary file in the destination folder, is
fsync'ed and then ``os.replace``'d over the target, so a crash never leaves a half-written
``checkpoint.pt``, ``best.pt``, ``config.json`` or CSV behind.
"""

from __future__ import annotations

import io
import os
import random
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mjdrive.run_folder import atomic_write_bytes, atomic_write_text

__all__ = [
    "CHECKPOINT_FORMAT",
    "CheckpointError",
    "atomic_write_bytes",
    "atomic_write_text",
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


def check_compatible(path: str | os.PathLike, ckpt: dict, *, obs_dim: int, n_actions: int,
                     hidden) -> None:
    """Raise :class:`CheckpointError` if ``ckpt`` was made for other dims / widths."""
    want = {"obs_dim": int(obs_dim), "n_actions": int(n_actions),
            "hidden": [int(h) for h in hidden]}
    got = {"obs_dim": ckpt.get("obs_dim"), "n_actions": ckpt.get("n_actions"),
           "hidden": list(ckpt.get("hidden") or [])}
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
