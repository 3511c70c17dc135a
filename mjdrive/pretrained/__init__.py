"""Reference policies shipped in the wheel: ``load("paper-dynamic")`` drives the paper track.

Each policy is two files in this folder: ``NAME.npz``, the DQN's Q-network as plain arrays
(``w0, b0, w1, b1, ...``; ``w`` has torch's ``(out, in)`` layout; read with
``allow_pickle=False``, so opening one runs no code), and ``NAME.json``, its card: the training
config, the env id and version it was trained and measured on, the mjdrive version, the track
and the greedy result measured from the fixed start with the command that measured it.

The forward pass is numpy because the core (``pip install mjdrive``) must not import torch:
a user without the trainer can still watch a trained car. It runs in float64, so a greedy
action never hinges on the float32 summation order of one BLAS or another. The files are
built by ``python -m mjdrive.train.policies.ship`` (which also writes the card's figures).
"""

from __future__ import annotations

import hashlib
import importlib.resources
import io
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.policy import QPolicy, mlp_q_values
from mjdrive.run_folder import atomic_write_bytes, atomic_write_text

__all__ = ["FORMAT", "PretrainedPolicy", "names", "load", "load_files", "write_files"]

#: bumped when the file layout changes incompatibly.
FORMAT = 1


def _folder() -> Path:
    return Path(str(importlib.resources.files(__name__)))


def names() -> list[str]:
    """Names of the shipped policies (a ``NAME.json`` card and ``NAME.npz`` each)."""
    folder = _folder()
    return sorted(p.stem for p in folder.glob("*.json") if (folder / f"{p.stem}.npz").is_file())


class PretrainedPolicy(QPolicy):
    """Greedy ``obs -> argmax_a Q(obs, a)`` of a ReLU MLP held as numpy arrays.

    A :class:`~mjdrive.evaluation.QPolicy`, like
    ``mjdrive.train.policies.torch_policy.GreedyPolicy``:
    calling it with one observation returns an ``int``; :meth:`act_batch` takes
    ``(n, obs_dim)``; :meth:`q_values` gives the Q-values of one observation. The forward
    pass is :func:`mjdrive.evaluation.mlp_q_values` in float64.

    Args:
        layers: ``[(w, b), ...]``, ``w`` of shape ``(out, in)``; ReLU between layers.
        card: the policy's card (see the module docstring).
        name: its name.
    """

    def __init__(
        self, layers: list[tuple[np.ndarray, np.ndarray]], card: dict, name: str = ""
    ) -> None:
        self.layers = [(np.asarray(w, np.float64), np.asarray(b, np.float64)) for w, b in layers]
        self.card = card
        self.name = name
        self.obs_dim = int(self.layers[0][0].shape[1])
        self.n_actions = int(self.layers[-1][0].shape[0])
        self.hidden = tuple(int(w.shape[0]) for w, _ in self.layers[:-1])
        self.meta = {
            "config": card.get("training", {}).get("config", {}),
            "card": card,
            "path": f"pretrained:{name}",
        }

    def q_batch(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of ``(n, obs_dim)`` (or one ``(obs_dim,)``) observations: ``(n, n_actions)``."""
        x = np.asarray(obs, dtype=np.float64)
        if x.size == 0 or x.shape[-1] != self.obs_dim:
            raise ValueError(
                f"observations must have {self.obs_dim} entries each (shape "
                f"(n, {self.obs_dim})), got shape {x.shape}"
            )
        return mlp_q_values(self.layers, x.reshape(-1, self.obs_dim))

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        """Greedy actions, shape ``(n,)``."""
        return self.q_batch(obs).argmax(axis=1)

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q(obs, a) for every action of one observation, float64."""
        return self.q_batch(obs)[0]

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.act_batch(obs)[0])

    def arrays(self) -> dict[str, np.ndarray]:
        """The layers as float32 arrays ``{"w0": ..., "b0": ..., ...}`` (the ``.npz`` keys)."""
        out = {}
        for i, (w, b) in enumerate(self.layers):
            out[f"w{i}"], out[f"b{i}"] = w.astype(np.float32), b.astype(np.float32)
        return out


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def load_files(folder: str | os.PathLike, name: str) -> PretrainedPolicy:
    """Load ``folder/NAME.npz`` + ``folder/NAME.json`` (what :func:`write_files` wrote).

    Raises:
        ValueError: a file is missing, damaged (checksum), or of another format.
    """
    folder = Path(folder)
    npz, js = folder / f"{name}.npz", folder / f"{name}.json"
    for p in (npz, js):
        if not p.is_file():
            raise ValueError(
                f"pretrained policy {name!r}: {p} is missing; reinstall mjdrive "
                "or rebuild it with `python -m mjdrive.train.policies.ship`"
            )
    try:
        card = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"pretrained policy {name!r}: card {js} is unreadable ({exc})") from exc
    if card.get("format") != FORMAT:
        raise ValueError(
            f"pretrained policy {name!r} has format {card.get('format')}, this "
            f"mjdrive reads format {FORMAT}; use the mjdrive version that shipped it"
        )
    want = card.get("weights", {}).get("sha256")
    if want and _sha256(npz) != want:
        raise ValueError(
            f"pretrained policy {name!r}: {npz} does not match the checksum in "
            f"{js.name} (damaged or replaced); reinstall mjdrive"
        )
    with np.load(npz, allow_pickle=False) as data:
        n = len([k for k in data.files if k.startswith("w")])
        try:
            layers = [(data[f"w{i}"], data[f"b{i}"]) for i in range(n)]
        except KeyError as exc:
            raise ValueError(f"pretrained policy {name!r}: {npz} lacks {exc}") from exc
    net = card.get("network", {})
    policy = PretrainedPolicy(layers, card, name)
    got = {"obs_dim": policy.obs_dim, "n_actions": policy.n_actions, "hidden": list(policy.hidden)}
    if any(net.get(k) != v for k, v in got.items()):
        raise ValueError(
            f"pretrained policy {name!r}: weights {got} do not match the card's "
            f"network {net}; the files are damaged, reinstall mjdrive"
        )
    return policy


def load(name: str) -> PretrainedPolicy:
    """The shipped greedy policy ``name`` (one of :func:`names`).

    Args:
        name: e.g. ``"paper-dynamic"``.

    Returns:
        A :class:`PretrainedPolicy`; ``.card`` holds its training config and measured results.

    Raises:
        ValueError: ``name`` is not shipped (the message lists the names).
    """
    if not isinstance(name, str) or name not in names():
        raise ValueError(f"no pretrained policy named {name!r}; shipped: {names()}")
    return load_files(_folder(), name)


def write_files(
    folder: str | os.PathLike, name: str, arrays: dict[str, np.ndarray], card: dict[str, Any]
) -> tuple[Path, Path]:
    """Write ``NAME.npz`` (``arrays``, float32) and ``NAME.json`` (``card`` + format, checksum).

    Returns:
        The two paths.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    npz, js = folder / f"{name}.npz", folder / f"{name}.json"
    buf = io.BytesIO()
    data: dict[str, Any] = {k: np.asarray(v, np.float32) for k, v in arrays.items()}
    np.savez(buf, allow_pickle=False, **data)
    atomic_write_bytes(npz, buf.getvalue())
    card = {
        "format": FORMAT,
        "name": name,
        **card,
        "weights": {"file": npz.name, "sha256": _sha256(npz)},
    }
    atomic_write_text(js, json.dumps(card, indent=2) + "\n")
    return npz, js
