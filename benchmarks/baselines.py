"""Baselines anyone can reproduce: the field's agents on mjdrive, one command per row, scored
by ``mjdrive-score``, aggregated into docs/BASELINES.md.

    python benchmarks/baselines.py run sb3-ppo --track paper --seed 0   # one row
    python benchmarks/baselines.py all                                  # every row, resumably
    python benchmarks/baselines.py all --backend ray --address auto     # every row on Ray
    python benchmarks/baselines.py table                                # write docs/BASELINES.md
    python benchmarks/baselines.py commands                             # the command of each row

A **row** is one agent trained on one track for one seed, for one env-step budget (``--steps``,
the same for every row), into ``OUT/<track>/<agent>-s<seed>/``, then its final policy scored
on the benchmark's protocol (``mjdrive.benchmark``, 20 + 20 drives, scoring seed 0). Agents:
SB3 DQN and PPO on the discrete id (``mjdrive/TrackDynamicStart-v1``), SB3 SAC and PPO on the
continuous one (``mjdrive/TrackContinuousDynamicStart-v1``), with rl-baselines3-zoo's
hyperparameters (``benchmarks/baseline_agents.py`` says which entry and why), and the mjdrive
reference DQN (``mjdrive-train``, the trainer's defaults, the dynamic start); tracks ``paper``
and ``technical``; seeds 0, 1, 2. Every command can be stopped (Ctrl-C, SIGTERM, a lost node)
and run again: it continues from the row's last checkpoint, and a scored row is skipped
(``benchmarks/baseline_runs.py``). Needs ``pip install -e ".[bench,stats]"`` (and ``ray``
for ``--backend ray``).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

if __package__ in (None, ""):  # `python benchmarks/baselines.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks.baseline_agents import AGENTS, agent_names  # noqa: E402
from benchmarks.baseline_runs import EXIT_INTERRUPTED, Row, row_status, run_row  # noqa: E402

#: The env-step budget of every row (``--steps``): see docs/BASELINES.md for why this one.
DEFAULT_STEPS = 500_000
TRACKS = ("paper", "technical")
SEEDS = (0, 1, 2)
#: The order ``all`` runs the agents in: the cheapest first, so that the table fills early
#: (SAC's update costs the most per env step by far).
RUN_ORDER = ("mjdrive-dqn", "sb3-ppo", "sb3-ppo-continuous", "sb3-dqn", "sb3-sac")
DEFAULT_OUT = "runs/baselines"
DEFAULT_MD = "docs/BASELINES.md"
SCRIPT = Path(__file__).resolve()


def _positive(kind: str):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"{kind} must be a whole number, got {text!r}"
            ) from None
        if value <= 0:
            raise argparse.ArgumentTypeError(f"{kind} must be > 0, got {value}")
        return value

    return parse


def _track(name: str) -> str:
    from mjdrive.assets import track_names

    if name not in track_names():
        raise argparse.ArgumentTypeError(
            f"unknown track {name!r}; the shipped tracks are {', '.join(track_names())} "
            f"(the baselines' rows are on {' and '.join(TRACKS)})"
        )
    return name


def _agent(name: str) -> str:
    if name not in AGENTS:
        raise argparse.ArgumentTypeError(
            f"unknown agent {name!r}; choose from {', '.join(agent_names())}"
        )
    return name


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"a seed must be a whole number >= 0, got {text!r}"
        ) from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"a seed must be >= 0, got {value}")
    return value


def _row_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--steps",
        type=_positive("--steps"),
        default=DEFAULT_STEPS,
        help=f"env-step budget of every row (default {DEFAULT_STEPS:,})",
    )
    p.add_argument("--out", default=DEFAULT_OUT, help=f"rows' parent folder ({DEFAULT_OUT})")
    p.add_argument(
        "--score-episodes",
        type=_positive("--score-episodes"),
        default=20,
        help="drives per scoring stream (publish with 20, the default)",
    )
    p.add_argument("--device", default="cpu", help="torch device of the learners (cpu)")
    p.add_argument(
        "--checkpoint-seconds",
        type=float,
        default=120.0,
        help="write a checkpoint every this many seconds of wall clock (120)",
    )


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="benchmarks/baselines.py", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train and score one row (continues a stopped one)")
    run.add_argument("agent", type=_agent, help=f"one of {', '.join(agent_names())}")
    run.add_argument("--track", type=_track, required=True, help="paper or technical")
    run.add_argument("--seed", type=_seed, required=True, help="the row's seed (0, 1, 2)")
    run.add_argument(
        "--threads",
        type=_positive("--threads"),
        help="threads stepping an SB3 row's cars (default: one per core)",
    )
    _row_options(run)
    every = sub.add_parser("all", help="every row not yet scored, resumably")
    every.add_argument(
        "--agents",
        nargs="+",
        type=_agent,
        default=list(RUN_ORDER),
        help=f"run in this order (default {' '.join(RUN_ORDER)})",
    )
    every.add_argument("--tracks", nargs="+", type=_track, default=list(TRACKS))
    every.add_argument("--seeds", nargs="+", type=_seed, default=list(SEEDS))
    every.add_argument(
        "--jobs",
        type=_positive("--jobs"),
        default=1,
        help="rows side by side (local: processes; ray: CPUs of a local cluster)",
    )
    every.add_argument("--backend", choices=("local", "ray"), default="local")
    every.add_argument("--address", help="--backend ray: a cluster to join (auto, HOST:PORT)")
    _row_options(every)
    cmds = sub.add_parser("commands", help="print the command of every row")
    cmds.add_argument("--steps", type=_positive("--steps"), default=DEFAULT_STEPS)
    table = sub.add_parser("table", help="aggregate the scored rows into docs/BASELINES.md")
    table.add_argument("--out", default=DEFAULT_OUT, help=f"rows' parent folder ({DEFAULT_OUT})")
    table.add_argument("--md", default=DEFAULT_MD, help=f"the page to write ({DEFAULT_MD})")
    table.add_argument(
        "--readme", default="README.md", help="whose top rows to rewrite (README.md)"
    )
    table.add_argument(
        "--steps",
        type=_positive("--steps"),
        default=DEFAULT_STEPS,
        help="the budget the page states while no row is scored (then: the rows' own)",
    )
    return p


def plan(agents, tracks, seeds, steps: int, score_episodes: int = 20) -> list[Row]:
    """Every row, agent by agent (in the order given), then track, then seed."""
    return [
        Row(AGENTS[a], t, s, steps, score_episodes) for a in agents for t in tracks for s in seeds
    ]


def _row_argv(row: Row, a: argparse.Namespace) -> list[str]:
    return [
        "run",
        row.agent.name,
        "--track",
        row.track,
        "--seed",
        str(row.seed),
        "--steps",
        str(row.steps),
        "--score-episodes",
        str(row.score_episodes),
        "--out",
        str(a.out),
        "--device",
        a.device,
        "--checkpoint-seconds",
        str(a.checkpoint_seconds),
    ]


def run_local(rows: list[Row], a: argparse.Namespace) -> int:
    """Each row a ``run`` process (its output in the row's log.txt), ``--jobs`` at once.

    SIGINT / SIGTERM are forwarded once to every running row (each writes a checkpoint); no
    new row starts. Returns 0, 130 when interrupted, 1 when a row failed.
    """
    from mjdrive.train.study.launch import child_env

    pending, running, failed = list(rows), [], []
    state = {"signum": None}

    def handle(signum, frame):
        if state["signum"] is None:
            print(
                "\n[baselines] stopping the running rows (each writes a checkpoint); run the "
                "same command again to continue",
                file=sys.stderr,
                flush=True,
            )
            for _, proc, _ in running:
                proc.send_signal(signal.SIGINT)
        state["signum"] = signum

    old = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        while pending or running:
            while pending and len(running) < a.jobs and state["signum"] is None:
                row = pending.pop(0)
                log = row.folder(a.out) / "log.txt"
                log.parent.mkdir(parents=True, exist_ok=True)
                f = open(log, "a", encoding="utf-8")  # noqa: SIM115 (closed below)
                proc = subprocess.Popen(
                    [sys.executable, str(SCRIPT), *_row_argv(row, a)],
                    stdout=f,
                    stderr=subprocess.STDOUT,
                    env=child_env(),
                    start_new_session=True,
                )
                running.append((row, proc, f))
                print(f"[baselines] {row.track} {row.name}: started (log {log})", flush=True)
            if state["signum"] is not None and not running:
                break
            time.sleep(0.5)
            for item in [r for r in running if r[1].poll() is not None]:
                row, proc, f = item
                f.close()
                running.remove(item)
                word = {0: "scored", EXIT_INTERRUPTED: "interrupted"}.get(proc.returncode)
                if word is None:
                    failed.append(row)
                    word = f"FAILED (exit code {proc.returncode}; see {f.name})"
                print(f"[baselines] {row.track} {row.name}: {word}", flush=True)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    if state["signum"] is not None:
        return EXIT_INTERRUPTED
    return 1 if failed else 0


def _ray_row(item: dict) -> dict:
    """The Ray task: one row in this worker (a retried task continues from the checkpoint)."""
    from benchmarks.baseline_agents import AGENTS
    from benchmarks.baseline_runs import Row, run_row

    row = Row(
        AGENTS[item["agent"]], item["track"], item["seed"], item["steps"], item["score_episodes"]
    )
    with (
        open(item["log"], "a", encoding="utf-8") as log,
        redirect_stdout(log),
        redirect_stderr(log),
    ):
        try:
            rc = run_row(
                row,
                item["out"],
                device=item["device"],
                checkpoint_seconds=item["checkpoint_seconds"],
            )
        except ValueError as exc:  # the row's problem (another row's folder...): the others run on
            print(f"baselines: error: {exc}", file=sys.stderr)
            rc = 2
    return {"row": f"{row.track} {row.name}", "returncode": rc, "log": item["log"]}


def run_ray(rows: list[Row], a: argparse.Namespace) -> int:
    """Every row a Ray task with one CPU (``mjdrive.train.study.ray_backend.RayBackend``)."""
    from mjdrive.train.study.ray_backend import RayBackend

    out = str(Path(a.out).resolve())  # every node resolves the same path (shared storage)
    items = [
        {
            "agent": r.agent.name,
            "track": r.track,
            "seed": r.seed,
            "steps": r.steps,
            "score_episodes": r.score_episodes,
            "out": out,
            "device": a.device,
            "checkpoint_seconds": a.checkpoint_seconds,
            "log": str(r.folder(out) / "log.txt"),
        }
        for r in rows
    ]
    if not rows:
        return 0
    for r in rows:
        r.folder(out).mkdir(parents=True, exist_ok=True)
    with RayBackend(a.address, num_cpus=a.jobs, cpus_per_run=1.0) as backend:
        results = backend.map(_ray_row, items)
    for res in results:
        word = "scored" if res["returncode"] == 0 else f"FAILED (see {res['log']})"
        print(f"[baselines] {res['row']}: {word}", flush=True)
    return 0 if all(r["returncode"] == 0 for r in results) else 1


def main(argv: list[str] | None = None) -> int:
    """The command; exit codes: 0 done, 1 a row failed, 2 bad options, 130 interrupted."""
    a = parser().parse_args(argv)
    if a.command == "commands":
        for row in plan(RUN_ORDER, TRACKS, SEEDS, a.steps):
            print(row.command())
        return 0
    try:
        if a.command == "table":
            from benchmarks.baselines_table import write_page

            print(f"wrote {write_page(a.out, a.md, steps=a.steps, readme=a.readme)}")
            return 0
        if not a.checkpoint_seconds > 0:
            raise ValueError(f"--checkpoint-seconds must be > 0, got {a.checkpoint_seconds}")
        if a.command == "run":
            row = Row(AGENTS[a.agent], a.track, a.seed, a.steps, a.score_episodes)
            return run_row(
                row,
                a.out,
                device=a.device,
                checkpoint_seconds=a.checkpoint_seconds,
                threads=a.threads,
            )
        rows = plan(a.agents, a.tracks, a.seeds, a.steps, a.score_episodes)
        todo = [r for r in rows if row_status(r, a.out) != "scored"]
        print(
            f"[baselines] {len(rows)} rows, {len(rows) - len(todo)} already scored; "
            f"{a.steps:,} env steps each, into {a.out}",
            flush=True,
        )
        return (run_ray if a.backend == "ray" else run_local)(todo, a)
    except ValueError as exc:
        print(f"baselines: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
