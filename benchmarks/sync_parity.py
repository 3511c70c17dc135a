"""Does ``--mode sync`` train exactly as another checkout does? Two runs, their files diffed.

    git -C /work/main worktree add /work/base-beae99c beae99c
    python benchmarks/sync_parity.py /work/base-beae99c . --track oval --env-steps 30000 \\
        | tee docs/benchmarks/sync_parity.txt
    python benchmarks/sync_parity.py /work/base-beae99c . -- --no-fused-adam   # B's switch

Runs ``python -m mjdrive.train.dqn`` once in each checkout (``PYTHONPATH`` starting with it,
loaded as ``benchmarks/compare_commits.py`` loads a checkout), with the same seed and settings
(``--mode sync``, ``--max-env-steps``, a short eq. 9 schedule so that greedy actions
matter, an evaluation every ``--eval-every`` episodes, one CPU thread; the arguments after
``--`` go to checkout B only), then compares, row by row and bit for bit as written,
``metrics.csv`` and ``eval.csv`` minus their ``wall_time`` column, and every tensor of the
final ``checkpoint.pt`` (the online and target weights, Adam's moments, and the counters both
have, but the wall time). Exit status 0:
identical; 1: they differ (the first difference of each file is printed).
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

if __package__ in (None, ""):  # `python benchmarks/sync_parity.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks import pairs  # noqa: E402

#: Columns that hold the clock, not the arithmetic.
CLOCK_COLUMNS = ("wall_time",)


def train_args(args: argparse.Namespace, runs_dir: Path) -> list[str]:
    """The mjdrive-train arguments both checkouts get."""
    return ["--mode", "sync", "--track", args.track, "--start", args.start,
            "--seed", str(args.seed), "--runs-dir", str(runs_dir), "--name", "run",
            "--max-env-steps", str(args.env_steps), "--max-episodes", "0",
            "--learning-starts", "1000", "--exploration-episodes", "5", "--eps-k-max", "40",
            "--eval-every", str(args.eval_every), "--checkpoint-every", "100000",
            "--checkpoint-every-seconds", "0", "--device", "cpu", "--torch-threads", "1",
            "--env-threads", "1", "--no-tensorboard", "--no-progress",
            "--no-save-buffer"]  # fmt: skip


def run(root: Path, argv: list[str], python: str) -> float:
    """Train in checkout ``root``; the wall seconds it took."""
    from benchmarks.compare_commits import environment, prepare

    prepare(root, python)
    t = time.perf_counter()
    proc = subprocess.run([python, "-m", "mjdrive.train.dqn", *argv], cwd=root,
                          env=environment(root), capture_output=True, text=True)  # fmt: skip
    if proc.returncode != 0:
        raise SystemExit(f"training in {root} failed ({proc.returncode}):\n{proc.stderr}")
    return time.perf_counter() - t


def csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    """The header and the rows of a CSV, without the clock columns."""
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    keep = [i for i, name in enumerate(header) if name not in CLOCK_COLUMNS]
    return [header[i] for i in keep], [[r[i] for i in keep] for r in body]


def diff_csv(a: Path, b: Path) -> str | None:
    """``None`` if equal, else the first difference in words."""
    (ha, ra), (hb, rb) = csv_rows(a), csv_rows(b)
    if ha != hb:
        return f"headers differ: {ha} vs {hb}"
    for k, (x, y) in enumerate(zip(ra, rb, strict=False)):
        if x != y:
            cols = [f"{h}: {u} vs {v}" for h, u, v in zip(ha, x, y, strict=True) if u != v]
            return f"row {k + 1} differs ({'; '.join(cols[:4])})"
    if len(ra) != len(rb):
        return f"{len(ra)} rows vs {len(rb)}"
    return None


def diff_checkpoints(a: Path, b: Path) -> str | None:
    """``None`` if every tensor of the two checkpoints is equal, bit for bit."""
    import torch

    ca, cb = (torch.load(p, map_location="cpu", weights_only=False) for p in (a, b))
    for key in ("q_net", "q_net_target"):
        for name, t in ca[key].items():
            if not torch.equal(t, cb[key][name]):
                d = (t - cb[key][name]).abs().max().item()
                return f"{key}.{name} differs (max |diff| {d:.3g})"
    sa, sb = ca["optimizer"]["state"], cb["optimizer"]["state"]
    for i, st in sa.items():
        for name, t in st.items():
            if torch.is_tensor(t) and not torch.equal(t, sb[i][name]):
                return f"Adam state {i}.{name} differs"
    ka, kb = ca["counters"], cb["counters"]  # the clock aside; a counter one side lacks too
    common = (set(ka) & set(kb)) - {"wall_time"}
    if any(ka[k] != kb[k] for k in common):
        return f"counters differ: {ka} vs {kb}"
    return None


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    extra: list[str] = []
    if "--" in argv:
        k = argv.index("--")
        argv, extra = argv[:k], argv[k + 1 :]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("a_dir", type=Path, help="checkout A (the baseline)")
    p.add_argument("b_dir", type=Path, help="checkout B")
    p.add_argument("--track", default="oval")
    p.add_argument("--start", default="dynamic", choices=["fixed", "dynamic"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--env-steps", type=int, default=30_000)
    p.add_argument("--eval-every", type=int, default=10)
    p.add_argument("--python", help="interpreter (default: this one)")
    args = p.parse_args(argv)
    python = args.python or sys.executable
    roots = {"A": args.a_dir.resolve(), "B": args.b_dir.resolve()}
    for name, root in roots.items():
        if not (root / "mjdrive" / "__init__.py").is_file():
            p.error(f"{name}: {root} is not a mjdrive checkout")
    from benchmarks.compare_commits import git_describe

    print(pairs.format_machine(pairs.machine_facts()))
    with tempfile.TemporaryDirectory(prefix="mjdrive-sync-parity-") as tmp:
        runs = {}
        for name, root in roots.items():
            d = Path(tmp) / name
            cmd = train_args(args, d) + (extra if name == "B" else [])
            wall = run(root, cmd, python)
            g = git_describe(root)
            print(f"{name}: {root} @ {g['commit'][:10]}{' (dirty)' if g['dirty'] else ''} "
                  f"{g['subject'][:70]}: {wall:.0f} s")  # fmt: skip
            runs[name] = d / "run"
        print(f"mjdrive-train {' '.join(train_args(args, Path('<runs>')))}"
              f"{'  (B also: ' + ' '.join(extra) + ')' if extra else ''}")  # fmt: skip
        a, b = runs["A"], runs["B"]
        n_rows = len(csv_rows(a / "metrics.csv")[1])
        results = {
            f"metrics.csv ({n_rows} episodes, minus wall_time)": diff_csv(
                a / "metrics.csv", b / "metrics.csv"
            ),
            f"eval.csv ({len(csv_rows(a / 'eval.csv')[1])} evaluations, minus wall_time)": (
                diff_csv(a / "eval.csv", b / "eval.csv")
            ),
            "checkpoint.pt (weights, target, Adam moments, counters)": diff_checkpoints(
                a / "checkpoint.pt", b / "checkpoint.pt"
            ),
        }
    for what, d in results.items():
        print(f"  {what}: {'identical' if d is None else 'DIFFERENT: ' + d}")
    same = all(d is None for d in results.values())
    print("A and B trained identically" if same else "A and B differ")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
