"""Build a shipped reference policy (``mjdrive/pretrained/NAME.{npz,json}``) from a best.pt.

    python -m mjdrive.train.policies.ship RUN_DIR/best.pt --name paper-dynamic

Copies the Q-network's weights into a pickle-free ``.npz``, drives the numpy policy that
:func:`mjdrive.pretrained.load` will return from the fixed start (one greedy episode, the
paper's evaluation) and writes the result into the card, so every figure on a card comes from
this command. ``mjdrive-eval --pretrained NAME`` repeats the measurement.
"""

from __future__ import annotations

import argparse
import datetime
import math
import os
import shlex
import sys
from pathlib import Path

import numpy as np
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.policies.torch_policy import evaluate_policy, load_policy, pretrained_q_network
from mjdrive.train.runs.checkpoint import CheckpointError

import mjdrive
from mjdrive.gym_env import ENV_IDS
from mjdrive.pretrained import PretrainedPolicy, load_files, write_files
from mjdrive.run_folder import EVAL, read_columns

__all__ = ["ENV_ID_OF_START", "arrays_from_q_network", "pretrained_q_network", "ship", "main"]

#: The Gymnasium id of each start protocol (what a card names).
ENV_ID_OF_START = {"fixed": "mjdrive/TrackFixedStart-v1", "dynamic": "mjdrive/TrackDynamicStart-v1"}


def arrays_from_q_network(q_net: QNetwork) -> dict[str, np.ndarray]:
    """``{"w0", "b0", ...}`` float32 arrays of a :class:`QNetwork` (torch ``(out, in)`` layout)."""
    from torch import nn

    linears = [m for m in q_net.net if isinstance(m, nn.Linear)]
    out = {}
    for i, lin in enumerate(linears):
        out[f"w{i}"] = lin.weight.detach().cpu().numpy().astype(np.float32)
        out[f"b{i}"] = lin.bias.detach().cpu().numpy().astype(np.float32)
    return out


def _plain(v):
    """JSON-safe: NaN -> None, numpy scalars -> Python."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _counters(meta: dict) -> dict:
    """The checkpoint's counters, with the wall time of its evaluation row in eval.csv.

    A best.pt carries the ``wall_time`` of the last periodic checkpoint before it, not its own.
    """
    counters = {k: v for k, v in (meta.get("counters") or {}).items() if k != "wall_time"}
    episode = (meta.get("eval") or {}).get("episode")
    rows = read_columns(Path(str(meta.get("path"))).parent / EVAL)
    if episode is not None and "episode" in rows and "wall_time" in rows:
        hit = np.flatnonzero(rows["episode"] == episode)
        if hit.size:
            counters["wall_time_s"] = float(rows["wall_time"][hit[-1]])
    return counters


def ship(
    checkpoint: str | os.PathLike,
    name: str,
    out_dir: str | os.PathLike | None = None,
    *,
    track: str | None = None,
    description: str = "",
    command: str | None = None,
) -> dict:
    """Write ``out_dir/NAME.npz`` and ``NAME.json`` from ``checkpoint`` and measure the card.

    Args:
        checkpoint: a best.pt / checkpoint.pt / run folder written by ``mjdrive-train``.
        name: policy name, e.g. ``"paper-dynamic"`` (letters, digits, ``-``, ``_``).
        out_dir: target folder (default: the installed ``mjdrive/pretrained`` folder).
        track: track of the measurement (default: the checkpoint's training track).
        description: one line for the card.
        command: the command line to record as how the files were built.

    Returns:
        The card as written.

    Raises:
        CheckpointError: missing or corrupt checkpoint.
        ValueError: a bad name, or the checkpoint's start protocol has no registered id.
    """
    if not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ValueError(f"name {name!r}: use letters, digits, '-' and '_' only")
    out_dir = Path(out_dir) if out_dir is not None else Path(mjdrive.pretrained.__file__).parent
    torch_policy = load_policy(checkpoint)
    cfg = dict(torch_policy.meta.get("config") or {})
    track = track or cfg.get("track", "paper")
    start = cfg.get("start", "dynamic")
    _check_env_ids(start)
    arrays = arrays_from_q_network(torch_policy.q_net)
    n = len(arrays) // 2
    policy = PretrainedPolicy([(arrays[f"w{i}"], arrays[f"b{i}"]) for i in range(n)], {}, name)
    result = _greedy_result(policy, track, cfg)
    built_by = command or f"python -m mjdrive.train.policies.ship {checkpoint} --name {name}"
    card = _card(name, policy, torch_policy.meta, track, start, description, result, built_by)
    return _write_and_check(out_dir, name, arrays, card, policy)


def _check_env_ids(start: str) -> None:
    """Raises ValueError unless ``start`` and ``"fixed"`` have registered Gymnasium ids."""
    for s in (start, "fixed"):
        if ENV_ID_OF_START.get(s) not in ENV_IDS:
            raise ValueError(
                f"start {s!r} has no registered Gymnasium id "
                f"({ENV_ID_OF_START.get(s)}); update ENV_ID_OF_START"
            )


def _greedy_result(policy: PretrainedPolicy, track: str, cfg: dict) -> dict:
    """The card's measurement: one greedy episode of the numpy policy from the fixed start."""
    return evaluate_policy(
        policy,
        track,
        "fixed",
        1,
        task_kwargs=cfg.get("task_kwargs"),
        environment_kwargs=cfg.get("environment_kwargs"),
        seed=0,
        trajectory=False,
    )[0]


def _card(
    name: str,
    policy: PretrainedPolicy,
    meta: dict,
    track: str,
    start: str,
    description: str,
    result: dict,
    built_by: str,
) -> dict:
    """The card (JSON-safe) of ``policy``: env ids, network, training run, greedy result."""
    cfg = dict(meta.get("config") or {})
    eval_id = ENV_ID_OF_START["fixed"]
    card = {
        "description": description or f"DQN greedy policy, {start}-start training on {track!r}",
        "track": track,
        "train_env_id": ENV_ID_OF_START[start],
        "eval_env_id": eval_id,
        "env_version": int(eval_id.rsplit("-v", 1)[1]),
        "mjdrive_version": mjdrive.__version__,
        "network": {
            "obs_dim": policy.obs_dim,
            "n_actions": policy.n_actions,
            "hidden": list(policy.hidden),
            "activation": "relu",
        },
        "training": {
            "config": cfg,
            "counters": _counters(meta),
            "best_eval": meta.get("eval"),
            "checkpoint": str(meta.get("path")),
        },
        "greedy_result": {
            "start": "fixed",
            "seed": 0,
            "episodes": 1,
            **{
                k: result[k]
                for k in (
                    "distance",
                    "completed",
                    "completion_time_min",
                    "steps",
                    "sim_time",
                    "return",
                    "collision",
                    "stalled",
                )
            },
            "forward": "numpy float64 (mjdrive.pretrained)",
            "command": f"mjdrive-eval --pretrained {name}",
            "built_by": built_by,
            "measured_on": datetime.date.today().isoformat(),
        },
    }
    return _plain(card)


def _write_and_check(
    out_dir: Path, name: str, arrays: dict[str, np.ndarray], card: dict, policy: PretrainedPolicy
) -> dict:
    """Writes the files and reads them back; returns the card read back.

    Raises:
        RuntimeError: the ``.npz`` read back does not give ``policy``'s Q-values.
    """
    write_files(out_dir, name, arrays, card)
    back = load_files(out_dir, name)  # the round trip gives the same network
    probe = np.random.default_rng(0).uniform(-1, 1, (64, policy.obs_dim))
    if not np.array_equal(back.q_batch(probe), policy.q_batch(probe)):
        raise RuntimeError(f"{out_dir}/{name}.npz does not read back the same network")
    return back.card


def main(argv: list[str] | None = None) -> int:
    """``python -m mjdrive.train.policies.ship``; returns the exit code."""
    p = argparse.ArgumentParser(
        prog="python -m mjdrive.train.policies.ship", description=__doc__.split("\n\n")[0]
    )
    p.add_argument("checkpoint", help="best.pt / checkpoint.pt, or a run folder")
    p.add_argument("--name", required=True, help="policy name, e.g. paper-dynamic")
    p.add_argument(
        "--out", default=None, help="target folder (default: the installed mjdrive/pretrained)"
    )
    p.add_argument("--track", default=None, help="measurement track (default: the run's)")
    p.add_argument("--description", default="", help="one line for the card")
    args = p.parse_args(argv)
    cmd = "python -m mjdrive.train.policies.ship " + shlex.join(
        sys.argv[1:] if argv is None else argv
    )
    try:
        card = ship(
            args.checkpoint,
            args.name,
            args.out,
            track=args.track,
            description=args.description,
            command=cmd,
        )
    except (CheckpointError, ValueError) as exc:
        print(f"ship: error: {exc}", file=sys.stderr)
        return 2
    r = card["greedy_result"]
    t = f"{r['completion_time_min']:.2f} min" if r["completed"] else "-"
    print(
        f"{args.name}: {card['track']} from the fixed start: distance {r['distance']:.1f} m, "
        f"traversal {'yes' if r['completed'] else 'no'}, completion time {t} "
        f"({r['steps']} steps)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
