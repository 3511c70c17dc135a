"""Two checkouts' env (and trainer) speed, interleaved, as paired ratios B / A.

    git worktree add /tmp/base-beae99c beae99c
    python benchmarks/compare_commits.py /tmp/base-beae99c . --track paper oval --repeats 5 \
        --steps 2000 --json compare.json [--train]

Each checkout runs in its own long-lived worker process (this file with ``--worker``) whose
``PYTHONPATH`` starts with the checkout, so ``import mjdrive`` is that checkout's code; the
worker checks that ``mjdrive`` (and ``mjdrive.models``, ``mjdrive.train``) import from inside
it before it measures anything. An editable install maps ``mjdrive.models`` and
``mjdrive.train`` to *its* checkout's ``models/`` and ``train/``; where a checkout's import
check fails, ``mjdrive/models -> ../models`` and ``mjdrive/train -> ../train`` are linked in
it (as ``scripts/mutation_testing.py`` does) and the check is run again.

Both workers build their envs once, then the parent asks them for one measurement at a time,
interleaved (``benchmarks.pairs.interleave``): every round measures every variant in A and
in B, next to each other (the order of A and B alternating from round to round), and each
round gives one paired ratio B / A per variant. Reported: the median of the paired ratios
with its min-max and quartiles.

Variants, per ``--track``:
  gym        ``gymnasium.make("mjdrive/TrackDynamicStart-v1", track=T)``, random actions,
             resets inside the timed loop; steps/s by the worker's CPU time (one thread).
  vector_t1  ``mjdrive.vector.TrackVectorEnv(8, "dynamic_start", T, num_threads=1)``; env
             steps/s by CPU time (one thread: robust to other jobs).
  vector_t2  the same on ``num_threads=2``; env steps/s by wall clock (two threads: on a
             shared machine the other jobs' load moves it).
  learner, train_async  (``--train``): updates/s of one learner update (the checkout's own
             ``benchmarks/train_speed.learner_cost``, CPU time) and env steps/s of the async
             trainer (its ``train_speed.ours(..., "async")``, wall), the trainer's defaults.

With two tracks, the per-step cost of the first over the second (``gym``: rate of the second
/ rate of the first, paired within one checkout and round) for A and for B.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ENV_ID = "mjdrive/TrackDynamicStart-v1"
VECTOR_ENVS = 8
VECTOR_THREADS = 2

#: The import check of a checkout (``sys.argv[1]``); exit status 3 names what imports from
#: elsewhere. ``mjdrive.train`` is checked only where it exists.
CHECK = """
import importlib, sys
from pathlib import Path
root = Path(sys.argv[1]).resolve()
out = {}
for name in ("mjdrive", "mjdrive.models", "mjdrive.train"):
    try:
        m = importlib.import_module(name)
    except ImportError:
        continue
    where = Path(m.__file__).resolve()
    out[name] = str(where)
    if root not in where.parents:
        sys.exit(3)
print(out)
"""


# ---------------------------------------------------------------------- worker
def _worker(root: Path, tracks: list[str], steps: int, vector_envs: int, train: dict | None):
    """Builds the envs of ``root``'s mjdrive, then answers one JSON line per request line
    (a variant name) on stdout: ``{"name", "wall", "cpu", "count"}``."""
    import importlib

    import gymnasium
    import numpy as np

    import mjdrive  # noqa: F401  (registers the Gymnasium ids)

    files = {}
    for name in ("mjdrive", "mjdrive.models", *(("mjdrive.train",) if train else ())):
        try:
            m = importlib.import_module(name)
        except ImportError:
            continue
        where = Path(m.__file__).resolve()
        if root not in where.parents:
            raise SystemExit(f"{name} imports from {where}, not from the checkout {root}")
        files[name] = str(where)
    from mjdrive.vector import TrackVectorEnv

    runs = {}
    closers = []
    rng = np.random.default_rng(0)
    for track in tracks:
        env = gymnasium.make(ENV_ID, track=track)
        n_act = int(env.action_space.n)
        acts = rng.integers(0, n_act, steps)

        def gym_run(env=env, acts=acts):
            t, c = time.perf_counter(), time.process_time()
            env.reset(seed=0)
            for a in acts:
                _, _, terminated, truncated, _ = env.step(a)
                if terminated or truncated:
                    env.reset()
            return time.perf_counter() - t, time.process_time() - c, len(acts)

        venv = TrackVectorEnv(vector_envs, "dynamic_start", track, num_threads=VECTOR_THREADS)
        closers.append(venv)
        vacts = rng.integers(0, n_act, (max(1, steps // vector_envs), vector_envs))

        def vector_run(venv=venv, vacts=vacts):
            t, c = time.perf_counter(), time.process_time()
            venv.reset(seed=0)
            for a in vacts:
                venv.step(a)
            return time.perf_counter() - t, time.process_time() - c, vacts.size

        venv1 = TrackVectorEnv(vector_envs, "dynamic_start", track, num_threads=1)
        closers.append(venv1)

        def vector1_run(venv=venv1, vacts=vacts):
            t, c = time.perf_counter(), time.process_time()
            venv.reset(seed=0)
            for a in vacts:
                venv.step(a)
            return time.perf_counter() - t, time.process_time() - c, vacts.size

        runs[f"gym:{track}"] = gym_run
        runs[f"vector_t1:{track}"] = vector1_run
        runs[f"vector_t2:{track}"] = vector_run
    if train:
        train_speed = importlib.import_module("benchmarks.train_speed")
        from mjdrive.train.config import TrainConfig

        d = TrainConfig()
        hp = dict(hidden=d.hidden, lr=d.lr, gamma=d.gamma, batch=d.batch_size,
                  buffer=d.buffer_size, starts=min(d.learning_starts, train["steps"] // 4),
                  train_freq=d.train_freq, gradient_steps=d.gradient_steps,
                  target_updates=d.target_update_interval, eps=0.1, num_envs=d.num_envs,
                  threads=1, env_threads=0, pin_learner=True)  # fmt: skip
        import torch

        torch.set_num_threads(1)

        def learner_run():
            r = train_speed.learner_cost(hp, train["updates"])
            return r["wall_s"] * train["updates"], r["cpu_s"] * train["updates"], train["updates"]

        def trainer_run():
            r = train_speed.ours(tracks[0], train["steps"], hp, "async")
            return r["wall_s"], r["wall_s"], r["steps_per_s"] * r["wall_s"]

        runs["learner"] = learner_run
        runs["train_async"] = trainer_run
    print(json.dumps({"ready": True, "files": files, "variants": list(runs)}), flush=True)
    for line in sys.stdin:
        name = line.strip()
        if not name:
            continue
        wall, cpu, count = runs[name]()
        print(json.dumps({"name": name, "wall": wall, "cpu": cpu, "count": count}), flush=True)
    for closable in closers:  # the vector envs' thread pools
        closable.close()


# ---------------------------------------------------------------------- parent
def environment(root: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(root), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def link_packages(root: Path) -> list[str]:
    """Links ``mjdrive/models`` and ``mjdrive/train`` to the checkout's own folders where
    absent; the links made."""
    made = []
    for name in ("models", "train"):
        link = root / "mjdrive" / name
        if (root / name).is_dir() and not link.exists() and not link.is_symlink():
            link.symlink_to(Path("..") / name, target_is_directory=True)
            made.append(str(link))
    return made


def prepare(root: Path, python: str) -> list[str]:
    """Makes ``root``'s mjdrive what its workers import (linking its packages if needed);
    the links made. Raises ``RuntimeError`` if it still imports from elsewhere."""
    if not (root / "mjdrive" / "__init__.py").is_file():
        raise RuntimeError(f"{root} is not a mjdrive checkout")

    def check() -> subprocess.CompletedProcess:
        return subprocess.run([python, "-c", CHECK, str(root)], env=environment(root),
                              cwd=root, capture_output=True, text=True)  # fmt: skip

    if check().returncode == 0:
        return []
    made = link_packages(root)
    proc = check()
    if proc.returncode != 0:
        raise RuntimeError(f"{root}: mjdrive does not import from the checkout: {proc.stderr}")
    return made


def git_describe(root: Path) -> dict:
    def git(*a: str) -> str:
        p = subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True)
        return p.stdout.strip() if p.returncode == 0 else ""

    status = git("status", "--porcelain", "--untracked-files=no")
    return {"dir": str(root), "commit": git("rev-parse", "HEAD"), "dirty": bool(status),
            "subject": git("log", "-1", "--format=%s")}  # fmt: skip


def start_worker(root: Path, args: argparse.Namespace, python: str):
    """One checkout's worker process (a :class:`benchmarks.pairs.LineWorker`):
    ``measure(name)`` is one run of a variant. Imported here, not at the top: the worker runs
    this file inside the other checkout, whose ``benchmarks`` may not have ``pairs``."""
    from benchmarks.pairs import LineWorker

    cmd = [python, os.path.abspath(__file__), "--worker", str(root), "--steps",
           str(args.steps), "--vector-envs", str(args.vector_envs),
           "--track", *args.track]  # fmt: skip
    if args.train:
        cmd += ["--train", "--train-steps", str(args.train_steps), "--updates",
                str(args.updates)]  # fmt: skip
    worker = LineWorker(cmd, root, environment(root))
    if not worker.ready.get("ready"):
        raise RuntimeError(f"the worker of {root} did not start: {worker.ready}")
    return worker


def rate(m: dict, variant: str) -> float:
    """The rate a variant is judged by: CPU time where one thread works, wall clock else."""
    one_thread = variant.startswith(("gym:", "vector_t1:")) or variant == "learner"
    return m["count"] / (m["cpu"] if one_thread else m["wall"])


LABELS = {
    "gym": f"Gymnasium {ENV_ID.split('/')[1]} (steps/s, CPU)",
    "vector_t1": "mjdrive.vector x{n}, 1 thread (env steps/s, CPU)",
    "vector_t2": f"mjdrive.vector x{{n}}, {VECTOR_THREADS} threads (env steps/s, wall)",
    "learner": "learner update (updates/s, CPU)",
    "train_async": "async trainer (env steps/s, wall)",
}


def label(variant: str, vector_envs: int = VECTOR_ENVS) -> str:
    kind, _, track = variant.partition(":")
    return f"{LABELS[kind].format(n=vector_envs)}{' on ' + track if track else ''}"


def compare(args: argparse.Namespace) -> dict:
    from benchmarks import pairs

    python = args.python or sys.executable
    roots = {"a": Path(args.a_dir).resolve(), "b": Path(args.b_dir).resolve()}
    facts = pairs.machine_facts()
    links = {k: prepare(r, python) for k, r in roots.items()}
    workers: dict[str, pairs.LineWorker] = {}
    try:
        for k, r in roots.items():
            workers[k] = start_worker(r, args, python)
        variants = workers["a"].ready["variants"]
        measures = {f"{side}|{v}": (lambda side=side, v=v: workers[side].measure(v))
                    for v in variants for side in ("a", "b")}  # fmt: skip
        samples = pairs.interleave(measures, args.repeats, warmup=1, alternate=True)
    finally:
        for w in workers.values():
            w.close()
    rates = {key: [rate(m, key.split("|")[1]) for m in ms] for key, ms in samples.items()}
    out: dict = {
        "command": " ".join([os.path.basename(sys.argv[0]), *sys.argv[1:]]),
        "machine": facts,
        "load_average_start": facts["load_average"],
        "load_average_end": pairs.load_average(),
        "settings": {k: v for k, v in vars(args).items() if k not in ("worker",)},
        "a": {**git_describe(roots["a"]), "files": workers["a"].ready["files"],
              "links_made": links["a"]},
        "b": {**git_describe(roots["b"]), "files": workers["b"].ready["files"],
              "links_made": links["b"]},
        "variants": {},
        "b_over_a": {},
    }  # fmt: skip
    for v in variants:
        a, b = rates[f"a|{v}"], rates[f"b|{v}"]
        r = pairs.ratio(b, a)
        out["variants"][v] = {"label": label(v, args.vector_envs), "a": a, "b": b,
                              "a_median": pairs.summary(a)["median"],
                              "b_median": pairs.summary(b)["median"], "b_over_a": r}  # fmt: skip
        out["b_over_a"][v] = r["median"]
    if len(args.track) >= 2:
        first, second = args.track[:2]
        out["cost_ratio_tracks"] = f"{first}/{second}"
        for side in ("a", "b"):  # per-step cost first / second = rate second / rate first
            out[f"{side}_cost_{first}_over_{second}"] = pairs.ratio(
                rates[f"{side}|gym:{second}"], rates[f"{side}|gym:{first}"]
            )
    return out


def report_lines(out: dict) -> list[str]:
    from benchmarks import pairs

    s = out["settings"]
    lines = [
        *([f"NOTE: {s['note']}"] if s.get("note") else []),
        pairs.format_machine(out["machine"]),
        f"load average at the start {out['load_average_start']}, at the end "
        f"{out['load_average_end']}",
        f"A: {out['a']['dir']} @ {out['a']['commit'][:10]}{' (dirty)' if out['a']['dirty'] else ''}"
        f" {out['a']['subject']}",
        f"B: {out['b']['dir']} @ {out['b']['commit'][:10]}{' (dirty)' if out['b']['dirty'] else ''}"
        f" {out['b']['subject']}",
        f"tracks {' '.join(s['track'])}; {s['steps']} steps per measurement; {s['repeats']} "
        f"rounds, A and B interleaved (order alternating), one warm-up round",
        "",
        f"  {'variant':<62} {'A median':>9} {'B median':>9}   B / A: median of the pairs [spread]",
    ]
    for v in out["variants"].values():
        lines.append(
            f"  {v['label']:<62} {v['a_median']:9.0f} {v['b_median']:9.0f}   "
            f"{pairs.format_ratio(v['b_over_a'])}"
        )
    if "cost_ratio_tracks" in out:
        first, second = out["cost_ratio_tracks"].split("/")
        lines.append("")
        lines.append(f"  per-step cost {first} / {second} (gym, paired within a checkout):")
        for side in ("a", "b"):
            r = out[f"{side}_cost_{first}_over_{second}"]
            lines.append(f"    {side.upper()}: {pairs.format_ratio(r)}")
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a_dir", nargs="?", help="checkout A (the baseline)")
    p.add_argument("b_dir", nargs="?", help="checkout B; ratios are B / A")
    p.add_argument("--track", nargs="+", default=["paper"], choices=["paper", "oval"])
    p.add_argument("--repeats", type=int, default=5, help="interleaved rounds (pairs)")
    p.add_argument("--steps", type=int, default=2000, help="env steps per measurement")
    p.add_argument("--vector-envs", type=int, default=VECTOR_ENVS, help=argparse.SUPPRESS)
    p.add_argument("--train", action="store_true", help="also the learner and async trainer")
    p.add_argument("--train-steps", type=int, default=5000, help="env steps of the trainer")
    p.add_argument("--updates", type=int, default=300, help="learner updates per measurement")
    p.add_argument("--python", help="interpreter of the workers (default: this one)")
    p.add_argument("--json", metavar="PATH", help="write every figure to PATH")
    p.add_argument("--note", help="a line printed first and kept in the JSON (the conditions)")
    p.add_argument("--worker", metavar="DIR", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.worker:
        train = {"steps": args.train_steps, "updates": args.updates} if args.train else None
        _worker(Path(args.worker).resolve(), args.track, args.steps, args.vector_envs, train)
        return 0
    if not (args.a_dir and args.b_dir):
        p.error("A_DIR and B_DIR are required")
    if args.repeats < 1:
        p.error(f"--repeats must be >= 1, got {args.repeats}")
    root = str(Path(__file__).resolve().parent.parent)  # this checkout's benchmarks.pairs
    if root not in sys.path:
        sys.path.append(root)
    out = compare(args)
    print("\n".join(report_lines(out)))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
