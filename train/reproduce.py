"""``mjdrive-reproduce``: the paper's fixed-vs-dynamic study with several seeds, one command.

For every (protocol, seed) it trains one DQN run in a subprocess
(``python -m mjdrive.train.dqn``), at most ``--jobs`` at once, then aggregates the run folders
into ``OUT/summary.json`` and ``OUT/RESULTS.md`` (the paper's reference table beside ours,
per-seed and aggregated tables, total compute), draws the figures into ``OUT/figs`` and, unless
``--no-generalization``, evaluates every run's ``best.pt`` in the generalisation cells of
:mod:`mjdrive.analysis.generalization` (``OUT/generalization.csv``).

Layout of ``OUT``::

    runs/<protocol>-s<seed>/      the trainer's run folder (config.json, metrics.csv, eval.csv,
                                  checkpoint.pt, best.pt, ...) + DONE once the trainer exited 0
    runs/<protocol>-s<seed>.log   the trainer's stdout and stderr (appended on every attempt)
    reproduce.json                every training invocation of this folder (command, machine)
    summary.json, RESULTS.md, generalization.csv, figs/

Resume: a job whose run folder has ``DONE`` is skipped; one with ``checkpoint.pt`` (an
interrupted or killed run) is continued with ``--resume`` and the same budget flags. The
trainer's ``--max-wall-time`` counts per process, so a resumed job gets a fresh wall-time
budget. Ctrl-C forwards SIGINT to the running trainers, waits until they have written their
final checkpoint and exits 130; run the same command again to continue.

Definitions (see docs/REPRODUCE.md): the *stall episode* of a run is the first evaluation
episode at which the best-so-far greedy distance reached 95 % of the run's final maximum; the
*first traversal* is the first ``eval.csv`` row with ``completed`` true.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import datetime as _dt
import functools
import json
import math
import os
import platform
import shlex
import signal
import subprocess
import sys
import time
import traceback
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.run_folder import read_columns

from .config import LOSS_CHOICES

PROTOCOLS = ("fixed", "dynamic")
#: Full-study defaults (the brief's budget: 20 min per run on a small CPU machine).
DEFAULTS: dict[str, Any] = {
    "seeds": 3, "track": "paper", "budget_minutes": 20.0, "k_max": 3000,
    "exploration_episodes": 100, "eps_power": 2.0, "fine_tune_episodes": 300,
    "eval_every": 50, "generalization_seconds": 600.0,
    "n_step": 3, "lr": 3e-4, "target_update_interval": 1000,
    "lr_decay_start": 650_000, "lr_decay_steps": 650_000, "lr_final": 3e-5, "loss": "mse",
}
#: ``--quick``: a few minutes on the oval; explicit options still override these.
QUICK: dict[str, Any] = {
    "seeds": 2, "track": "oval", "budget_minutes": 1.0, "k_max": 300,
    "exploration_episodes": 20, "eps_power": 2.0, "fine_tune_episodes": 50,
    "eval_every": 10, "generalization_seconds": 30.0,
    "n_step": 3, "lr": 3e-4, "target_update_interval": 1000,
    "lr_decay_start": 0, "lr_decay_steps": 0, "lr_final": 3e-5, "loss": "mse",
}
#: Episodes of the generalisation cells (full, quick).
GEN_CAPS = {"full": {"n_starts": 10, "n_randomized": 3}, "quick": {"n_starts": 2,
                                                                   "n_randomized": 1}}
#: Seed of every generalisation evaluation (the same cells for every run).
GEN_SEED = 0
#: Stall episode: best-so-far greedy distance >= this fraction of the run's maximum.
STALL_FRACTION = 0.95
#: Fractions of a run (of its training episodes) at which the greedy distance is reported;
#: 0.725 is the paper's episode 29 000 of 40 000.
FRACTIONS = (0.1, 0.25, 0.5, 0.725, 1.0)
DONE = "DONE"
EXIT_INTERRUPTED = 130

#: The paper's results (shared/SPEC.md), shown beside ours.
PAPER_TRACK_M = 6845.0
PAPER_EPISODES = 40_000


# ---------------------------------------------------------------------- CLI
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="mjdrive-reproduce",
        description="Train fixed- and dynamic-start DQN runs over several seeds and aggregate "
                    "them against the paper's results (docs/REPRODUCE.md).")
    d = DEFAULTS
    p.add_argument("--out", default="results", help="output folder (default: results)")
    p.add_argument("--seeds", type=int, default=None,
                   help=f"seeds 0..N-1 per protocol (default {d['seeds']}; quick 2)")
    p.add_argument("--first-seed", type=int, default=0,
                   help="first seed: train seeds F..F+N-1 instead of 0..N-1, e.g. to add "
                        "seeds to a study or rerun one seed (default 0)")
    p.add_argument("--track", default=None,
                   help=f"track name or centerline CSV (default {d['track']}; quick oval)")
    p.add_argument("--protocols", nargs="+", choices=PROTOCOLS, default=list(PROTOCOLS),
                   help="protocols to train (default: fixed dynamic)")
    p.add_argument("--budget-minutes", type=float, default=None,
                   help=f"wall-time budget per run and process, minutes "
                        f"(default {d['budget_minutes']:g}; quick 1)")
    p.add_argument("--k-max", type=int, default=None,
                   help=f"k_max of eq. 9, episodes (default {d['k_max']}; quick 300)")
    p.add_argument("--exploration-episodes", type=int, default=None,
                   help=f"eps = 1 episodes of eq. 9 (default {d['exploration_episodes']}; "
                        "quick 20)")
    p.add_argument("--eps-power", type=float, default=None,
                   help=f"power p of eq. 9 (default {d['eps_power']:g})")
    p.add_argument("--fine-tune-episodes", type=int, default=None,
                   help=f"stop this many episodes after the first full traversal "
                        f"(default {d['fine_tune_episodes']}; quick 50)")
    p.add_argument("--eval-every", type=int, default=None,
                   help=f"greedy evaluation period, episodes (default {d['eval_every']}; "
                        "quick 10)")
    p.add_argument("--n-step", type=int, default=None,
                   help=f"n-step return of the learner (default {d['n_step']}; 1 = the "
                        "paper's 1-step target; see docs/RESULTS.md for why 3)")
    p.add_argument("--lr", type=float, default=None,
                   help=f"Adam learning rate (default {d['lr']:g})")
    p.add_argument("--target-update-interval", type=int, default=None,
                   help=f"updates between target syncs (default "
                        f"{d['target_update_interval']})")
    p.add_argument("--lr-decay-start", type=int, default=None,
                   help=f"env step where the linear lr decay begins (default "
                        f"{d['lr_decay_start']}; see docs/RESULTS.md for why)")
    p.add_argument("--lr-decay-steps", type=int, default=None,
                   help=f"env steps of the decay from --lr to --lr-final (default "
                        f"{d['lr_decay_steps']}; 0 = constant lr; quick 0)")
    p.add_argument("--lr-final", type=float, default=None,
                   help=f"learning rate after the decay (default {d['lr_final']:g})")
    p.add_argument("--loss", choices=LOSS_CHOICES, default=None,
                   help=f"TD loss of the learner (default {d['loss']}: it drove the first "
                        "paper-track traversals, huber never did; the studies in "
                        "docs/RESULTS.md before 2026-12-16 ran with huber)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="trainers run at once (default: os.cpu_count())")
    p.add_argument("--quick", action="store_true",
                   help="a few-minute check: oval, 2 seeds, 1 min per run, tiny caps")
    p.add_argument("--no-generalization", action="store_true",
                   help="skip the generalisation evaluation of best.pt")
    p.add_argument("--generalization-seconds", type=float, default=None,
                   help="sim-time cap of each generalisation episode, s (default 600; quick "
                        "30; 0 = the task's own limit)")
    p.add_argument("--extra-args", default="",
                   help="more mjdrive-train options, one shell-quoted string, appended last "
                        "(they override ours), e.g. \"--num-envs 2 --double-dqn\" or --save-buffer")
    p.add_argument("--aggregate-only", action="store_true",
                   help="train nothing; re-aggregate the run folders already in OUT/runs")
    return p


def _glue_extra_args(argv: Sequence[str]) -> list[str]:
    """``--extra-args --save-buffer`` -> ``--extra-args=--save-buffer``.

    argparse refuses a value that looks like an option (one word starting with '-'), and a
    trainer option is exactly what --extra-args carries.
    """
    out, items = [], list(argv)
    i = 0
    while i < len(items):
        if items[i] == "--extra-args" and i + 1 < len(items):
            out.append(f"--extra-args={items[i + 1]}")
            i += 2
        else:
            out.append(items[i])
            i += 1
    return out


def resolve_args(argv: Sequence[str] | None) -> argparse.Namespace:
    args = build_parser().parse_args(_glue_extra_args(sys.argv[1:] if argv is None else argv))
    base = QUICK if args.quick else DEFAULTS
    for key, value in base.items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    args.protocols = list(dict.fromkeys(args.protocols))
    errors = []
    if args.seeds < 1:
        errors.append(f"--seeds must be >= 1, got {args.seeds}")
    if args.first_seed < 0:
        errors.append(f"--first-seed must be >= 0, got {args.first_seed}")
    if args.jobs < 1:
        errors.append(f"--jobs must be >= 1, got {args.jobs}")
    if not args.budget_minutes > 0:
        errors.append(f"--budget-minutes must be > 0, got {args.budget_minutes}")
    if args.generalization_seconds < 0:
        errors.append("--generalization-seconds must be >= 0")
    if args.n_step < 1:
        errors.append(f"--n-step must be >= 1, got {args.n_step}")
    if not args.lr > 0:
        errors.append(f"--lr must be > 0, got {args.lr}")
    if args.target_update_interval < 1:
        errors.append(f"--target-update-interval must be >= 1, got {args.target_update_interval}")
    if args.lr_decay_start < 0 or args.lr_decay_steps < 0:
        errors.append("--lr-decay-start and --lr-decay-steps must be >= 0 env steps")
    if args.lr_decay_steps > 0 and not 0 <= args.lr_final <= args.lr:
        errors.append(f"--lr-final must be in [0, --lr={args.lr:g}], got {args.lr_final:g}")
    try:
        args.extra = shlex.split(args.extra_args)
    except ValueError as exc:
        errors.append(f"--extra-args is not a valid shell string: {exc}")
    if errors:
        build_parser().error("; ".join(errors))
    return args


# ---------------------------------------------------------------------- jobs
@dataclass
class Job:
    name: str
    protocol: str
    seed: int
    run_dir: Path
    log: Path
    cmd: list[str] = field(default_factory=list)
    resumed: bool = False
    skipped: bool = False
    returncode: int | None = None
    proc: subprocess.Popen | None = None
    started: float = 0.0
    seconds: float = 0.0


def run_name(protocol: str, seed: int) -> str:
    return f"{protocol}-s{seed}"


def trainer_flags(args: argparse.Namespace, protocol: str, seed: int) -> list[str]:
    """The mjdrive-train options of one job (the same for a fresh start and a resume)."""
    return [
        "--track", str(args.track), "--start", protocol, "--seed", str(seed),
        "--exploration-episodes", str(args.exploration_episodes),
        "--eps-k-max", str(args.k_max), "--eps-power", f"{args.eps_power:g}",
        "--fine-tune-episodes", str(args.fine_tune_episodes),
        "--max-episodes", "0", "--max-wall-time", f"{args.budget_minutes * 60.0:g}",
        "--eval-every", str(args.eval_every), "--no-progress", "--torch-threads", "1",
        "--n-step", str(args.n_step), "--lr", f"{args.lr:g}",
        "--target-update-interval", str(args.target_update_interval),
        "--lr-decay-start", str(args.lr_decay_start), "--lr-decay-steps",
        str(args.lr_decay_steps), "--lr-final", f"{args.lr_final:g}", "--loss", args.loss,
        *args.extra,
    ]


#: How a job starts the trainer: ``python -m mjdrive.train.dqn`` would put the working
#: directory first on ``sys.path``, and in a source checkout its ``mjdrive/`` folder (which
#: lacks the ``train`` subpackage the wheel maps in) would shadow the installed package.
_TRAINER_BOOTSTRAP = ("import sys; sys.path[:] = [p for p in sys.path if p not in ('', '.')]; "
                      "from mjdrive.train.dqn import main; sys.exit(main())")


def plan_jobs(args: argparse.Namespace, out: Path) -> list[Job]:
    """One job per (protocol, seed); DONE runs are skipped, checkpointed ones resumed."""
    runs = out / "runs"
    jobs = []
    for protocol in args.protocols:
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            name = run_name(protocol, seed)
            job = Job(name, protocol, seed, runs / name, runs / f"{name}.log")
            base = [sys.executable, "-c", _TRAINER_BOOTSTRAP]
            flags = trainer_flags(args, protocol, seed)
            if (job.run_dir / DONE).is_file():
                job.skipped = True
            elif (job.run_dir / "checkpoint.pt").is_file():
                job.resumed = True
                job.cmd = base + ["--resume", str(job.run_dir)] + flags
            else:
                job.cmd = base + ["--name", name, "--runs-dir", str(runs)] + flags
            jobs.append(job)
    return jobs


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[var] = "1"
    # the child must import this very package, also from a source checkout
    root = str(Path(__file__).resolve().parents[1])
    if (Path(root) / "mjdrive").is_dir():
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _start(job: Job) -> None:
    job.run_dir.parent.mkdir(parents=True, exist_ok=True)
    if not job.resumed and job.run_dir.exists():
        # a folder without checkpoint.pt (a run killed before its first checkpoint): the
        # trainer would append to its CSVs, so keep it aside and start clean
        stale = job.run_dir.with_name(f"{job.name}.stale-{time.strftime('%Y%m%d-%H%M%S')}")
        job.run_dir.rename(stale)
        print(f"[reproduce] {job.name}: no checkpoint.pt in the old run folder; moved it to "
              f"{stale} and starting fresh", flush=True)
    log = open(job.log, "a", encoding="utf-8")  # noqa: SIM115 (closed in _finish)
    log.write(f"\n# {_now()} {'resume' if job.resumed else 'start'}: {shlex.join(job.cmd)}\n")
    log.flush()
    job.started = time.monotonic()
    # a new session: a terminal Ctrl-C reaches only us, and we forward exactly one SIGINT
    job.proc = subprocess.Popen(job.cmd, stdout=log, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, env=_child_env(),
                                start_new_session=True)
    job.proc._mjdrive_log = log  # type: ignore[attr-defined]
    print(f"[reproduce] {job.name}: {'resumed' if job.resumed else 'started'} "
          f"(pid {job.proc.pid}, log {job.log})", flush=True)


def _finish(job: Job) -> None:
    assert job.proc is not None
    job.returncode = job.proc.returncode
    job.seconds = time.monotonic() - job.started
    job.proc._mjdrive_log.close()  # type: ignore[attr-defined]
    job.proc = None
    if job.returncode == 0:
        (job.run_dir / DONE).write_text(json.dumps({
            "finished": _now(), "returncode": 0, "seconds_this_attempt": job.seconds,
            "command": job.cmd}, indent=2) + "\n", encoding="utf-8")
        msg = "finished"
    elif job.returncode == EXIT_INTERRUPTED:
        msg = "interrupted (checkpoint written; rerun to resume)"
    else:
        msg = f"FAILED with exit code {job.returncode}; last lines of {job.log}:\n" + _tail(
            job.log)
    print(f"[reproduce] {job.name}: {msg} after {job.seconds:.0f} s", flush=True)


def _tail(path: Path, n: int = 15) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return "  (no log)"
    return "\n".join("  " + line for line in lines[-n:])


def run_jobs(jobs: list[Job], n_parallel: int) -> bool:
    """Runs the jobs, at most ``n_parallel`` at once. Returns False if interrupted."""
    pending = [j for j in jobs if not j.skipped]
    for j in jobs:
        if j.skipped:
            print(f"[reproduce] {j.name}: already finished ({j.run_dir / DONE}); skipped",
                  flush=True)
    running: list[Job] = []
    state = {"signum": None}

    def handle(signum, frame):
        if state["signum"] is None:
            print(f"\n[reproduce] {signal.Signals(signum).name}: stopping the running "
                  "trainers (they write a final checkpoint); rerun the same command to "
                  "resume", file=sys.stderr, flush=True)
        state["signum"] = signum
        for job in running:
            if job.proc is not None and job.proc.poll() is None:
                try:
                    job.proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass

    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, handle)
        except ValueError:  # not the main thread
            pass
    try:
        while pending or running:
            while pending and len(running) < n_parallel and state["signum"] is None:
                job = pending.pop(0)
                _start(job)
                running.append(job)
            if state["signum"] is not None and not running:
                break
            time.sleep(0.2)
            for job in list(running):
                if job.proc is not None and job.proc.poll() is not None:
                    _finish(job)
                    running.remove(job)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return state["signum"] is None


# ---------------------------------------------------------------------- reading runs
def read_csv(path: Path) -> dict[str, np.ndarray]:
    """Columns of a trainer CSV as float arrays (blank cells NaN, true/false 1/0)."""
    return read_columns(path)


def _num(x) -> float | None:
    """JSON-friendly float: None for missing / NaN."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _int(x) -> int | None:
    v = _num(x)
    return None if v is None else int(round(v))


def stall_episode(episodes: np.ndarray, distances: np.ndarray,
                  fraction: float = STALL_FRACTION) -> int | None:
    """First eval episode at which the best-so-far greedy distance reached ``fraction`` of
    the final maximum (None without evaluations)."""
    ok = np.isfinite(distances) & np.isfinite(episodes)
    ep, d = episodes[ok], distances[ok]
    if d.size == 0:
        return None
    order = np.argsort(ep, kind="stable")
    ep, d = ep[order], d[order]
    best = np.maximum.accumulate(d)
    return int(ep[int(np.argmax(best >= fraction * best[-1]))])


# trainer settings a report compares across runs: a folder aggregated from several studies
# (--aggregate-only) may mix them, and its table must say so
RUN_SETTINGS = ("loss", "max_wall_time", "max_env_steps", "n_step", "lr", "lr_decay_start",
                "lr_decay_steps", "lr_final", "target_update_interval", "eps_k_max",
                "exploration_episodes", "eps_power", "fine_tune_episodes", "eval_every",
                "eval_starts", "reward_scale", "double_dqn", "hidden", "num_envs")


# what a config.json written before an option existed was trained with
SETTINGS_BEFORE_OPTION = {"loss": "huber", "eval_starts": 0}


@functools.cache
def _trainer_defaults() -> dict:
    from .config import TrainConfig

    return json.loads(json.dumps(dataclasses.asdict(TrainConfig())))  # tuples as lists


def run_settings(cfg: dict) -> dict:
    """RUN_SETTINGS of one config.json; a key it lacks takes the value the trainer used
    before that option existed (else the current default)."""
    defaults = _trainer_defaults()
    return {k: cfg[k] if k in cfg else SETTINGS_BEFORE_OPTION.get(k, defaults.get(k))
            for k in RUN_SETTINGS}


def _shared(runs: list[dict], key: str) -> bool:
    """Whether every run was trained with the same value of the config.json ``key``."""
    return len({json.dumps(r.get("train_settings", {}).get(key)) for r in runs}) <= 1


def differing_settings(runs: list[dict]) -> list[str]:
    """The RUN_SETTINGS keys whose value is not the same in every run (config.json)."""
    return [k for k in RUN_SETTINGS if not _shared(runs, k)]


def summarize_run(run_dir: Path) -> dict:
    """Every per-run number of the study, from config.json, metrics.csv and eval.csv."""
    run_dir = Path(run_dir)
    cfg = {}
    if (run_dir / "config.json").is_file():
        cfg = json.loads((run_dir / "config.json").read_text(encoding="utf-8"))
    m = read_csv(run_dir / "metrics.csv")
    e = read_csv(run_dir / "eval.csv")
    start = str(cfg.get("start") or "unknown").removesuffix("_start")
    out: dict[str, Any] = {
        "run": run_dir.name, "path": str(run_dir), "protocol": start,
        "seed": cfg.get("seed"), "track": cfg.get("track"), "done": (run_dir / DONE).is_file(),
        "has_best": (run_dir / "best.pt").is_file(),
        "train_settings": run_settings(cfg),
    }
    m_ep = m.get("episode", np.zeros(0))
    n_ep = len(m_ep)
    out["episodes"] = _int(np.nanmax(m_ep)) if n_ep else 0
    out["env_steps"] = _int(m["env_steps"][-1]) if n_ep else 0
    out["wall_time_s"] = _num(m["wall_time"][-1]) if n_ep else 0.0
    # eps = 1 phase: the paper's "first 1000 episodes"
    n_early = min(int(cfg.get("exploration_episodes") or 1000), n_ep)
    out["early_episodes"] = n_early
    out["early_mean_distance"] = (_num(np.nanmean(m["distance"][:n_early])) if n_early
                                  else None)
    out["train_max_distance"] = _num(np.nanmax(m["distance"])) if n_ep else None

    out["failures"] = failure_summary(run_dir, cfg)
    ep = e.get("episode", np.zeros(0))
    out["evals"] = int(len(ep))
    # the eval file can hold a later episode than metrics after a kill; take the larger
    if len(ep):
        out["episodes"] = max(out["episodes"], _int(np.nanmax(ep)))
        out["env_steps"] = max(out["env_steps"] or 0, _int(np.nanmax(e["env_steps"])))
        wall_e = _num(np.nanmax(e["wall_time"]))
        out["wall_time_s"] = max(out["wall_time_s"] or 0.0, wall_e or 0.0)
    keys_none = ("max_distance", "max_distance_episode", "max_distance_env_steps",
                 "stall_episode", "stall_fraction_of_run", "first_traversal_episode",
                 "first_traversal_env_steps", "first_traversal_wall_time_s",
                 "lap_time_first_min", "lap_time_best_min", "lap_time_best_episode",
                 "lap_time_reduction_pct")
    out.update(dict.fromkeys(keys_none))
    out["traversals"] = 0
    out["distance_at_fraction"] = {f"{f:g}": None for f in FRACTIONS}
    if not len(ep):
        return out
    d = e["distance"]
    order = np.argsort(ep, kind="stable")
    ep, d = ep[order], d[order]
    steps, wall = e["env_steps"][order], e["wall_time"][order]
    completed = np.nan_to_num(e["completed"][order]) > 0.5
    lap = e["completion_time_min"][order]
    if np.isfinite(d).any():
        i = int(np.nanargmax(d))  # argmax: the first row with the maximum
        out["max_distance"] = _num(d[i])
        out["max_distance_episode"] = _int(ep[i])
        out["max_distance_env_steps"] = _int(steps[i])
        out["stall_episode"] = stall_episode(ep, d)
        if out["episodes"]:
            out["stall_fraction_of_run"] = out["stall_episode"] / out["episodes"]
    total = out["episodes"] or int(ep[-1])
    for f in FRACTIONS:
        at = ep <= f * total + 1e-9
        out["distance_at_fraction"][f"{f:g}"] = _num(d[at][-1]) if at.any() else None
    out["traversals"] = int(completed.sum())
    if completed.any():
        i = int(np.argmax(completed))
        out["first_traversal_episode"] = _int(ep[i])
        out["first_traversal_env_steps"] = _int(steps[i])
        out["first_traversal_wall_time_s"] = _num(wall[i])
        out["lap_time_first_min"] = _num(lap[i])
        laps = np.where(completed & np.isfinite(lap), lap, np.inf)
        j = int(np.argmin(laps))
        if np.isfinite(laps[j]):
            out["lap_time_best_min"] = _num(laps[j])
            out["lap_time_best_episode"] = _int(ep[j])
            first = out["lap_time_first_min"]
            if first:
                out["lap_time_reduction_pct"] = 100.0 * (first - laps[j]) / first
    return out


#: Training episodes (the last ones of a run) that the failure map is drawn from.
FAILURE_EPISODES = 2000


def failure_summary(run_dir: Path, cfg: dict) -> dict | None:
    """Where the run's last training episodes ended (`mjdrive.analysis.crash_map`), or None.

    None when the run has no metrics rows or its track cannot be loaded here.
    """
    from mjdrive.analysis import crash_map
    from mjdrive.track import TrackError, load_track

    path = run_dir / "metrics.csv"
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))[-FAILURE_EPISODES:]
    if not rows or "start_arc_length" not in rows[0]:
        return None
    try:
        track = load_track(cfg.get("track") or "paper")
        cm = crash_map.crash_map(rows, track)
    except (TrackError, ValueError, OSError):
        return None
    h = np.nan_to_num(cm.hazard, nan=-1.0)
    worst = int(np.argmax(h))
    return {
        "episodes": cm.episodes,
        "from_episode": _int(_num(rows[0].get("episode"))),
        "traversal_probability": cm.traversal_probability(track.goal_s or track.length),
        "features": cm.by_feature(),
        "worst_bin_m": [float(cm.edges[worst]), float(cm.edges[worst + 1])],
        "worst_bin_label": cm.labels[worst],
        "worst_bin_hazard": float(cm.hazard[worst]),
    }


# ---------------------------------------------------------------------- aggregation
AGG_METRICS = (
    ("max_distance", "max greedy distance (m)"),
    ("stall_episode", "stall episode (95 % of max)"),
    ("early_mean_distance", "mean training distance, eps = 1 phase (m)"),
    ("first_traversal_episode", "first traversal: episode"),
    ("first_traversal_env_steps", "first traversal: env steps"),
    ("first_traversal_wall_time_s", "first traversal: wall time (s)"),
    ("lap_time_first_min", "lap time at first traversal (min)"),
    ("lap_time_best_min", "best lap time (min)"),
    ("lap_time_reduction_pct", "lap time reduction (%)"),
    ("episodes", "episodes"),
    ("env_steps", "env steps"),
    ("wall_time_s", "wall time (s)"),
)


def aggregate_protocol(runs: list[dict]) -> dict:
    """``mjdrive.analysis.stats.aggregate`` of every per-run metric over the seeds that have it."""
    from mjdrive.analysis.stats import aggregate

    res: dict[str, Any] = {"n_runs": len(runs),
                           "traversed": sum(r["first_traversal_episode"] is not None
                                            for r in runs)}
    for key, _ in AGG_METRICS:
        vals = [r[key] for r in runs if r.get(key) is not None]
        res[key] = aggregate(vals) if vals else {"n": 0}
    for f in FRACTIONS:
        vals = [r["distance_at_fraction"][f"{f:g}"] for r in runs
                if r["distance_at_fraction"][f"{f:g}"] is not None]
        res[f"distance_at_{f:g}"] = aggregate(vals) if vals else {"n": 0}
    return res


# ---------------------------------------------------------------------- generalisation
GEN_COLUMNS = ("run", "protocol", "seed", "cell", "track", "episodes", "completion_rate",
               "mean_distance", "mean_distance_fraction", "mean_completion_time_min")


def held_out_tracks(train_track: str) -> list[str]:
    from mjdrive.assets import track_names

    label = Path(str(train_track)).stem
    return [t for t in track_names() if t not in (label, "oval")]


def _generalize_one(task: dict) -> list[dict]:
    """Worker: the generalisation rows of one best.pt (cached in the run folder)."""
    import torch

    torch.set_num_threads(1)
    from mjdrive.analysis.generalization import evaluate_generalization

    from .evaluate import load_policy

    best = Path(task["best"])
    cache = best.parent / "generalization.json"
    key = {k: task[k] for k in ("train_track", "held_out", "n_starts", "n_randomized",
                                "max_episode_seconds", "seed")}
    key["best_mtime"] = best.stat().st_mtime
    if cache.is_file():
        try:
            saved = json.loads(cache.read_text(encoding="utf-8"))
            if saved.get("key") == key:
                return saved["rows"]
        except (OSError, ValueError):
            pass
    rows = evaluate_generalization(
        load_policy(best), train_track=task["train_track"], held_out=task["held_out"],
        n_starts=task["n_starts"], n_randomized=task["n_randomized"],
        max_episode_seconds=task["max_episode_seconds"], seed=task["seed"])
    rows = [{k: (_num(v) if isinstance(v, float) else v) for k, v in r.items()} for r in rows]
    cache.write_text(json.dumps({"key": key, "rows": rows}) + "\n", encoding="utf-8")
    return rows


def run_generalization(args: argparse.Namespace, runs: list[dict], out: Path) -> list[dict]:
    caps = GEN_CAPS["quick" if args.quick else "full"]
    secs = float(args.generalization_seconds) or None
    tasks = []
    for r in runs:
        if not r["has_best"]:
            print(f"[reproduce] generalisation: {r['run']} has no best.pt; skipped", flush=True)
            continue
        track = r["track"] or args.track
        tasks.append({"run": r, "best": str(Path(r["path"]) / "best.pt"),
                      "train_track": track, "held_out": held_out_tracks(track),
                      "max_episode_seconds": secs, "seed": GEN_SEED, **caps})
    results: list[list[dict] | None] = [None] * len(tasks)
    if len(tasks) > 1 and args.jobs > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        payload = [{k: v for k, v in t.items() if k != "run"} for t in tasks]
        with ProcessPoolExecutor(max_workers=min(args.jobs, len(tasks)),
                                 mp_context=mp.get_context("spawn")) as pool:
            for i, rows in enumerate(pool.map(_generalize_one, payload)):
                results[i] = rows
    else:
        for i, t in enumerate(tasks):
            results[i] = _generalize_one({k: v for k, v in t.items() if k != "run"})
    rows_out = []
    for t, rows in zip(tasks, results, strict=True):
        for row in rows or []:
            rows_out.append({"run": t["run"]["run"], "protocol": t["run"]["protocol"],
                             "seed": t["run"]["seed"], **{k: row.get(k) for k in GEN_COLUMNS
                                                          if k in row}})
    with open(out / "generalization.csv", "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(GEN_COLUMNS), extrasaction="ignore")
        w.writeheader()
        for row in rows_out:
            w.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in GEN_COLUMNS})
    return rows_out


def generalization_matrix(rows: list[dict]) -> dict:
    """protocol -> cell -> median (over seeds) completion rate and distance fraction."""
    mat: dict[str, dict[str, dict]] = {}
    for r in rows:
        mat.setdefault(r["protocol"], {}).setdefault(r["cell"], {"c": [], "f": []})
        cell = mat[r["protocol"]][r["cell"]]
        cell["c"].append(r["completion_rate"])
        cell["f"].append(r["mean_distance_fraction"])
    res: dict[str, dict[str, dict]] = {}
    for proto, cells in mat.items():
        res[proto] = {}
        for cell, v in cells.items():
            c = [x for x in v["c"] if x is not None]
            f = [x for x in v["f"] if x is not None]
            res[proto][cell] = {"n": len(v["c"]),
                                "completion_rate": float(np.median(c)) if c else None,
                                "distance_fraction": float(np.median(f)) if f else None}
    return res


# ---------------------------------------------------------------------- report
def machine_info() -> dict:
    from importlib import metadata

    info = {"platform": platform.platform(), "machine": platform.machine(),
            "processor": platform.processor() or None, "cpu_count": os.cpu_count(),
            "python": platform.python_version()}
    for pkg in ("torch", "mujoco", "dm-control"):
        try:
            info[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            info[pkg] = None
    return info


def _f(x, fmt: str = ".0f", none: str = "-") -> str:
    return none if x is None else format(x, fmt)


def _agg_cell(a: dict, fmt: str = ".0f") -> str:
    if not a or a.get("n", 0) == 0:
        return "-"
    return (f"{a['median']:{fmt}} [{a['q25']:{fmt}}, {a['q75']:{fmt}}]; IQM {a['iqm']:{fmt}} "
            f"({a['iqm_ci_low']:{fmt}}-{a['iqm_ci_high']:{fmt}}), n={a['n']}")


def _med(a: dict, fmt: str = ".0f") -> str:
    return "-" if not a or a.get("n", 0) == 0 else format(a["median"], fmt)


def paper_rows(agg: dict, track_len: float | None) -> list[tuple[str, str, str]]:
    fx, dy = agg.get("fixed"), agg.get("dynamic")
    rows = []
    if fx:
        rows.append(("fixed start, first ~1000 episodes (ours: the eps = 1 phase, training "
                     "episodes)", "20-40 m per episode",
                     f"{_med(fx['early_mean_distance'], '.1f')} m per episode"))
        rows.append(("fixed start, episode 29 000 of 40 000 (ours: greedy at 72.5 % of the "
                     "run)", "≈ 820 m", f"{_med(fx['distance_at_0.725'])} m"))
        rows.append((
            "fixed start plateau (ours: max greedy distance; stall episode of total)",
            "≈ 960 m; no progress after episode 37 000 of 40 000",
            f"{_med(fx['max_distance'])} m; stall at episode {_med(fx['stall_episode'])} "
            f"of {_med(fx['episodes'])}"))
        rows.append(("fixed start, full traversals", "none",
                     f"{fx['traversed']} of {fx['n_runs']} seeds"))
    if dy:
        length = f" of {track_len:.0f} m" if track_len else ""
        if dy["traversed"]:
            first = (f"episode {_med(dy['first_traversal_episode'])} "
                     f"({_med(dy['first_traversal_env_steps'])} env steps, "
                     f"{_med(dy['first_traversal_wall_time_s'])} s wall; "
                     f"{dy['traversed']} of {dy['n_runs']} seeds{length})")
            lap = (f"{_med(dy['lap_time_first_min'], '.2f')} min -> "
                   f"{_med(dy['lap_time_best_min'], '.2f')} min "
                   f"(-{_med(dy['lap_time_reduction_pct'], '.0f')} %)")
        else:
            first = f"none in {dy['n_runs']} seeds{length}"
            lap = "- (no traversal)"
        rows.append(("dynamic start: first full collision-free traversal",
                     f"episodes 53 000-54 000 ({PAPER_TRACK_M:.0f} m)", first))
        rows.append(("lap time: first traversal -> after fine-tuning (reduction)",
                     "11.0 min -> 6.2 min by episode 90 000 (-43 %)", lap))
    return rows


PER_SEED_HEAD = (
    "run", "protocol", "seed", "finished", "episodes", "env steps", "wall (s)",
    "max greedy distance (m) @ episode", "stall episode",
    *(f"greedy (m) at {f:g} of run" for f in FRACTIONS),
    "first traversal: episode / env steps / wall (s)", "lap first -> best (min)", "reduction")


VARIES = "(varies: see the table below)"
# report setting -> the trainer's config.json key it was passed as (the same name unless
# listed; budget_minutes is max_wall_time / 60)
SETTING_FROM_RUN = {"budget_minutes": "max_wall_time", "k_max": "eps_k_max",
                    **{k: k for k in ("exploration_episodes", "eps_power", "fine_tune_episodes",
                                      "eval_every", "n_step", "lr", "target_update_interval",
                                      "lr_decay_start", "lr_decay_steps", "lr_final", "loss")}}


def settings_from_runs(settings: dict, runs: list[dict]) -> dict:
    """The report's settings as the runs were trained (their config.json): a value all runs
    share replaces the command's, one they do not share reads VARIES."""
    out = dict(settings)
    for key, cfg_key in SETTING_FROM_RUN.items():
        if not runs or runs[0].get("train_settings", {}).get(cfg_key) is None:
            continue
        if not _shared(runs, cfg_key):
            out[key] = VARIES
            continue
        value = runs[0]["train_settings"][cfg_key]
        out[key] = value / 60.0 if key == "budget_minutes" else value
    return out


def _g(v) -> str:
    return v if isinstance(v, str) else f"{v:g}"


def write_results_md(summary: dict, path: Path) -> None:
    L: list[str] = []
    a = summary["settings"]
    L += ["# mjdrive: fixed vs dynamic start, reproduced", "",
          f"Generated {summary['generated']} by `mjdrive-reproduce` "
          "(definitions: docs/REPRODUCE.md).", "", "## Machine and command", ""]
    mi = summary["machine"]
    L += [f"- machine: `{mi['platform']}`, {mi['cpu_count']} CPUs"
          + (f", processor `{mi['processor']}`" if mi.get("processor") else "")
          + f", python {mi['python']}, torch {mi.get('torch')}, mujoco {mi.get('mujoco')}"]
    for cmd in summary.get("train_commands", []):
        L.append(f"- training command ({cmd['time']}): `{cmd['command']}`")
    L.append(f"- this report: `{summary['command']}`")
    L += [f"- settings: track `{a['track']}`"
          + (f" ({summary['track_length_m']:.0f} m start to goal)"
             if summary.get("track_length_m") else "")
          + f", protocols {', '.join(a['protocols'])}, seeds {_seed_range(a)}, budget "
          f"{_g(a['budget_minutes'])} min per run and process, eq. 9 with k_max {a['k_max']}, "
          f"{a['exploration_episodes']} exploration episodes, p = {_g(a['eps_power'])}, "
          f"fine-tune {a['fine_tune_episodes']} episodes after the first traversal, greedy "
          f"eval every {a['eval_every']} episodes"
          + (f", learner n-step {a['n_step']}, lr {_g(a['lr'])}, target sync every "
             f"{a['target_update_interval']} updates" if a.get("n_step") else "")
          + (f", lr decayed linearly to {_g(a['lr_final'])} over env steps "
             + (f"{a['lr_decay_start']}-{a['lr_decay_start'] + a['lr_decay_steps']}"
                if VARIES not in (a["lr_decay_start"], a["lr_decay_steps"]) else VARIES)
             if a.get("lr_decay_steps") else "")
          + (f", TD loss {a['loss']}" if a.get("loss") else "")
          + (f", extra trainer options `{a['extra_args']}`" if a.get("extra_args") else ""),
          ""]
    differ = differing_settings(summary["runs"])
    if differ:
        L += ["**The runs were not all trained with the same settings.** Those that differ, "
              "from each run's config.json (`max_wall_time`: the budget in s; 0: none):", "",
              "| run | " + " | ".join(differ) + " |", "|" + " --- |" * (1 + len(differ))]
        for r in summary["runs"]:
            ts = r.get("train_settings", {})
            L.append(f"| {r['run']} | " + " | ".join(
                "-" if ts.get(k) is None else f"{ts[k]:g}" if isinstance(ts[k], float)
                else str(ts[k]) for k in differ) + " |")
        L.append("")
    L += ["## The paper's results beside ours", "",
          "Ours: medians over seeds. The paper ran one seed for 40 000-90 000 episodes on a "
          f"{PAPER_TRACK_M:.0f} m track; we run a fixed wall-time budget per seed, so episode "
          "counts are not comparable one to one.", "",
          "| result | paper | ours |", "| --- | --- | --- |"]
    for r in paper_rows(summary["aggregate"], summary.get("track_length_m")):
        L.append(f"| {r[0]} | {r[1]} | {r[2]} |")
    L += ["", "## Per seed", "",
          "| " + " | ".join(PER_SEED_HEAD) + " |", "|" + " --- |" * len(PER_SEED_HEAD)]
    for r in summary["runs"]:
        ft = ("-" if r["first_traversal_episode"] is None else
              f"{r['first_traversal_episode']} / {r['first_traversal_env_steps']} / "
              f"{_f(r['first_traversal_wall_time_s'])}")
        lap = ("-" if r["lap_time_first_min"] is None else
               f"{_f(r['lap_time_first_min'], '.2f')} -> {_f(r['lap_time_best_min'], '.2f')}"
               f" (ep {_f(r['lap_time_best_episode'], 'd')})")
        L.append(
            f"| {r['run']} | {r['protocol']} | {r['seed']} | {'yes' if r['done'] else 'no'} | "
            f"{r['episodes']} | {r['env_steps']} | {_f(r['wall_time_s'])} | "
            f"{_f(r['max_distance'], '.1f')} @ {_f(r['max_distance_episode'], 'd')} | "
            f"{_f(r['stall_episode'], 'd')} | "
            + " | ".join(_f(r["distance_at_fraction"][f"{f:g}"], ".1f") for f in FRACTIONS)
            + f" | {ft} | {lap} | {_f(r['lap_time_reduction_pct'], '.0f')}"
            + (" % |" if r["lap_time_reduction_pct"] is not None else " |"))
    L += ["", "## Aggregated over seeds", "",
          "median [q25, q75]; IQM (bootstrap 95 % CI), n = seeds with a value "
          "(`mjdrive.analysis.stats.aggregate`). First-traversal and lap-time rows count only the "
          "seeds that reached a traversal.", "",
          "| metric | " + " | ".join(summary["aggregate"]) + " |",
          "|" + " --- |" * (1 + len(summary["aggregate"]))]
    protos = list(summary["aggregate"])
    L.append("| seeds with a full traversal | " + " | ".join(
        f"{summary['aggregate'][p]['traversed']} of {summary['aggregate'][p]['n_runs']}"
        for p in protos) + " |")
    fmts = {"lap_time_first_min": ".2f", "lap_time_best_min": ".2f",
            "early_mean_distance": ".1f", "max_distance": ".1f"}
    for key, label in AGG_METRICS:
        L.append(f"| {label} | " + " | ".join(
            _agg_cell(summary["aggregate"][p][key], fmts.get(key, ".0f")) for p in protos)
            + " |")
    for f in FRACTIONS:
        L.append(f"| greedy distance at {f:g} of the run (m) | " + " | ".join(
            _agg_cell(summary["aggregate"][p][f"distance_at_{f:g}"], ".1f") for p in protos)
            + " |")
    fails = [r for r in summary["runs"] if r.get("failures")]
    if fails:
        L += ["", "## Where the runs fail", "",
              f"The last {FAILURE_EPISODES} training episodes of each run (with their eps), "
              "binned by where they ended along the track (`python -m "
              "mjdrive.analysis.crash_map RUN`). P(traversal): the product over the 25 m bins "
              "from start to goal of (1 - failures / entries), the chance that one such "
              "episode from the fixed start gets through. Share: of all collisions and stalls, "
              "those in bins labelled hairpin (>= 150 deg of turn within the bin +/- 10 m), "
              "corner (>= 30 deg), straight.", "",
              "| run | episodes | P(traversal) | hairpin share | corner share | "
              "straight share | most dangerous bin (m): failures per entry |",
              "|" + " --- |" * 7]
        for r in fails:
            f = r["failures"]
            share = {k: f"{v['failure_share']:.0%}" for k, v in f["features"].items()}
            a0, a1 = f["worst_bin_m"]
            prob = f["traversal_probability"]
            prob = "- (a bin never entered)" if not math.isfinite(prob) else f"{prob:.2g}"
            L.append(f"| {r['run']} | {f['episodes']} (from {f['from_episode']}) | "
                     f"{prob} | {share.get('hairpin', '-')} | "
                     f"{share.get('corner', '-')} | {share.get('straight', '-')} | "
                     f"{a0:.0f}-{a1:.0f} ({f['worst_bin_label']}): "
                     f"{f['worst_bin_hazard']:.2f} |")
    c = summary["compute"]
    L += ["", "## Compute", "",
          f"{c['runs']} runs, {c['env_steps']} env steps, {c['episodes']} episodes, "
          f"{c['wall_time_s'] / 60.0:.1f} min ({c['wall_time_s'] / 3600.0:.2f} h) of "
          "trainer wall time in total (sum over runs; the training commands above say "
          "how many ran at a time)."]
    gen = summary.get("generalization")
    if gen:
        cells = list(dict.fromkeys(c for p in gen.values() for c in p))
        L += ["", "## Generalisation of best.pt", "",
              "Median over seeds of completion rate / mean distance fraction (distance over "
              "the track's start-to-goal arc); per-run rows in "
              "[generalization.csv](generalization.csv).", "",
              "| protocol | " + " | ".join(cells) + " |", "|" + " --- |" * (1 + len(cells))]
        for proto, row in gen.items():
            L.append(f"| {proto} | " + " | ".join(
                "-" if cell not in row else
                f"{_f(row[cell]['completion_rate'], '.2f')} / "
                f"{_f(row[cell]['distance_fraction'], '.3f')}" for cell in cells) + " |")
    elif summary.get("generalization_note"):
        L += ["", "## Generalisation of best.pt", "", summary["generalization_note"]]
    L += ["", "## Figures", ""]
    if summary.get("figures"):
        L += [f"- [{Path(p).name}]({p})" for p in summary["figures"]]
    else:
        L.append(summary.get("figures_note") or "none")
    path.write_text("\n".join(L) + "\n", encoding="utf-8")


# ---------------------------------------------------------------------- main steps
def _now() -> str:
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


def _command_line(argv: Sequence[str] | None) -> str:
    return shlex.join(["mjdrive-reproduce", *(sys.argv[1:] if argv is None else argv)])


def find_run_dirs(out: Path) -> list[Path]:
    runs = out / "runs"
    if not runs.is_dir():
        return []
    return sorted((p for p in runs.iterdir() if p.is_dir() and (p / "config.json").is_file()
                   and ".stale-" not in p.name), key=_run_sort_key)


def _run_sort_key(p: Path):
    proto, _, seed = p.name.rpartition("-s")
    order = PROTOCOLS.index(proto) if proto in PROTOCOLS else len(PROTOCOLS)
    return (order, proto, int(seed) if seed.isdigit() else 0, p.name)


def aggregate_out(args: argparse.Namespace, out: Path, run_dirs: list[Path],
                  command: str, jobs: list[Job] | None = None) -> dict:
    runs = [summarize_run(d) for d in run_dirs]
    protos = list(dict.fromkeys([p for p in PROTOCOLS if any(r["protocol"] == p for r in runs)]
                                + [r["protocol"] for r in runs]))
    agg = {p: aggregate_protocol([r for r in runs if r["protocol"] == p]) for p in protos}
    track = runs[0]["track"] if runs and runs[0]["track"] else args.track
    track_len = None
    try:
        from mjdrive.track import load_track

        track_len = float(load_track(track).goal_s)
    except Exception:  # noqa: BLE001 (a report without the length is still a report)
        pass
    history = _read_history(out)
    settings = _settings(args)
    if args.aggregate_only and history and history[-1].get("settings"):
        settings = history[-1]["settings"]  # what the runs were trained with
        settings.setdefault("loss", SETTINGS_BEFORE_OPTION["loss"])  # before --loss existed
    if args.aggregate_only:  # the report covers the runs found, not one command's plan
        settings = {**settings_from_runs(settings, runs), "protocols": protos}
        seeds = sorted({int(r["seed"]) for r in runs if r["seed"] is not None})
        if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))):
            settings.update(first_seed=seeds[0], seeds=len(seeds))
    summary: dict[str, Any] = {
        "generated": _now(), "command": command, "machine": machine_info(),
        "train_commands": history, "track_length_m": track_len,
        "definitions": {
            "stall_episode": f"first eval episode at which the best-so-far greedy distance "
                             f"reached {STALL_FRACTION:.0%} of the run's final maximum",
            "first_traversal": "first eval.csv row with completed true",
            "lap_time_reduction_pct": "100 * (first lap - best lap) / first lap, over "
                                      "completed evals",
            "early_mean_distance": "mean training-episode distance over the first "
                                   "exploration_episodes episodes (eps = 1)",
            "distance_at_fraction": "greedy distance of the last eval at or before that "
                                    "fraction of the run's episodes",
        },
        "settings": settings,
        "runs": runs, "aggregate": agg,
        "compute": {"runs": len(runs),
                    "env_steps": int(sum(r["env_steps"] or 0 for r in runs)),
                    "episodes": int(sum(r["episodes"] or 0 for r in runs)),
                    "wall_time_s": float(sum(r["wall_time_s"] or 0.0 for r in runs))},
    }
    if jobs is not None:
        summary["jobs"] = [{"run": j.name, "skipped": j.skipped, "resumed": j.resumed,
                            "returncode": j.returncode, "seconds": j.seconds,
                            "command": shlex.join(j.cmd) if j.cmd else None} for j in jobs]
    # figures
    figs = out / "figs"
    if run_dirs:
        try:
            from mjdrive.analysis import plots

            plots.main([str(d) for d in run_dirs] + ["-o", str(figs)])
            summary["figures"] = sorted(str(p.relative_to(out)) for p in figs.glob("*.png"))
        except Exception as exc:  # noqa: BLE001 (the numbers must still be written)
            traceback.print_exc()
            summary["figures_note"] = f"plotting failed: {exc!r}"
    # generalisation
    if args.no_generalization:
        summary["generalization_note"] = "skipped (--no-generalization)"
    elif runs:
        rows = run_generalization(args, runs, out)
        summary["generalization"] = generalization_matrix(rows)
        summary["generalization_settings"] = {
            **GEN_CAPS["quick" if args.quick else "full"], "seed": GEN_SEED,
            "max_episode_seconds": float(args.generalization_seconds) or None,
            "held_out": held_out_tracks(track)}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    write_results_md(summary, out / "RESULTS.md")
    return summary


def _seed_range(a: dict) -> str:
    """The last invocation's seeds: "5" for 0..4, "3-4" from --first-seed 3, "3 only" for one."""
    first, n = int(a.get("first_seed") or 0), int(a["seeds"])
    if first == 0:
        return str(n)
    return f"{first} only" if n == 1 else f"{first}-{first + n - 1}"


def _settings(args: argparse.Namespace) -> dict:
    return {k: getattr(args, k) for k in (
        "track", "protocols", "seeds", "first_seed", "budget_minutes", "k_max",
        "exploration_episodes", "eps_power", "fine_tune_episodes", "eval_every", "jobs", "quick",
        "generalization_seconds", "n_step", "lr", "target_update_interval", "lr_decay_start",
        "lr_decay_steps", "lr_final", "loss", "extra_args")}


def _read_history(out: Path) -> list[dict]:
    path = out / "reproduce.json"
    if path.is_file():
        try:
            return json.loads(path.read_text(encoding="utf-8")).get("invocations", [])
        except (OSError, ValueError):
            return []
    return []


def _record_invocation(out: Path, command: str, args: argparse.Namespace) -> None:
    history = _read_history(out)
    history.append({"time": _now(), "command": command, "cwd": os.getcwd(),
                    "settings": _settings(args), "machine": machine_info()})
    (out / "reproduce.json").write_text(json.dumps({"invocations": history}, indent=2) + "\n",
                                        encoding="utf-8")


def main(argv: Sequence[str] | None = None) -> int:
    """``mjdrive-reproduce``; returns the exit code (0, 1 some job failed, 130 interrupted)."""
    args = resolve_args(argv)
    command = _command_line(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = None
    status = 0
    if args.aggregate_only:
        run_dirs = find_run_dirs(out)
        if not run_dirs:
            print(f"mjdrive-reproduce: error: no run folders with config.json under "
                  f"{out / 'runs'}", file=sys.stderr)
            return 2
    else:
        _record_invocation(out, command, args)
        jobs = plan_jobs(args, out)
        t0 = time.monotonic()
        print(f"[reproduce] {len(jobs)} runs ({sum(not j.skipped for j in jobs)} to train), "
              f"{min(args.jobs, len(jobs))} at a time, {args.budget_minutes:g} min each",
              flush=True)
        if not run_jobs(jobs, args.jobs):
            print(f"[reproduce] interrupted; resume with: {command}", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"[reproduce] training done in {time.monotonic() - t0:.0f} s", flush=True)
        failed = [j for j in jobs if j.returncode not in (None, 0)]
        if failed:
            status = 1
            print("[reproduce] failed runs: " + ", ".join(
                f"{j.name} (exit {j.returncode}, {j.log})" for j in failed), file=sys.stderr)
        run_dirs = [j.run_dir for j in jobs if (j.run_dir / "config.json").is_file()]
    summary = aggregate_out(args, out, run_dirs, command, jobs)
    print(f"[reproduce] wrote {out / 'RESULTS.md'} and {out / 'summary.json'} "
          f"({summary['compute']['runs']} runs)", flush=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
