"""Does a test catch a resume that forgets a random state? One deleted restore at a time.

    .venv/bin/python scripts/check_resume_mutations.py [--tests tests/test_resume_real.py]
        [--only NAME ...] [--keep] [--list]

Copies the checkout (``git ls-files``: tracked files and untracked ones git does not ignore,
so no ``.venv``) to a temporary folder, checks that the selected tests pass there, then for
each random-state restore of a resume (``build_run`` in ``train/run.py``; and, as finer rows,
what those call: the three global generators of ``train.checkpoint.set_rng_state``, the
replay's generator, the envs' ``set_rng_state``) replaces that one
statement of the copy with ``pass``, runs the tests in the copy with this interpreter and
prints which tests failed. A restore whose deletion no test notices is a hole in the tests
(or a dead restore).

The copy's own code is imported, not this checkout's editable install: the copy's root goes
first on ``PYTHONPATH`` and, since the editable finder maps ``mjdrive.models`` and
``mjdrive.train`` to this checkout's ``models/`` and ``train/``, the copy links
``mjdrive/models`` and ``mjdrive/train`` to its own folders (found first, as the editable
finder is the last on ``sys.meta_path``). The script checks where the modules import from
before it runs anything. ``PYTHONDONTWRITEBYTECODE`` is set, so no stale bytecode of an edit
is ever reused.

Each restore is found by its source line; one that does not occur exactly once (the code
moved on) stops the script with exit status 2 before any test runs.

Exit status: 0 if every deletion was caught, 1 if some survived, 2 if the unmutated copy
fails its tests or a restore's line is not found.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUN = "train/run.py"
CKPT = "train/checkpoint.py"
DEFAULT_TESTS = ["tests/test_resume_real.py"]


@dataclass(frozen=True)
class Restore:
    """One restore statement: ``line`` (stripped, a whole line of ``path``) becomes ``pass``."""

    name: str
    path: str
    line: str

    def delete(self, text: str) -> str:
        lines = text.splitlines(keepends=True)
        hits = [i for i, ln in enumerate(lines) if ln.strip() == self.line]
        if len(hits) != 1:
            raise ValueError(
                f"{self.name}: the line {self.line!r} occurs {len(hits)} times in {self.path} "
                "(expected once); update RESTORES in scripts/check_resume_mutations.py"
            )
        old = lines[hits[0]]
        indent = old[: len(old) - len(old.lstrip())]
        lines[hits[0]] = f"{indent}pass  # deleted: {self.line}\n"
        return "".join(lines)


RESTORES = [
    # --- build_run's restores (train/run.py)
    Restore("python/numpy/torch global RNGs", RUN, 'set_rng_state(ckpt["rng"])'),
    Restore(
        "exploration RNG (explore_rng)",
        RUN,
        'explore_rng.bit_generator.state = ckpt["explore_rng"]',
    ),
    Restore("replay + its RNG (--save-buffer)", RUN, 'buffer.load_state_dict(ckpt["buffer"])'),
    Restore(
        "replay RNG (buffer_rng, --no-save-buffer)",
        RUN,
        'buffer.rng.bit_generator.state = ckpt["buffer_rng"]',
    ),
    Restore(
        "env start draws (set_env_rng_states)",
        RUN,
        "set_env_rng_states(envs, env_rng[: cfg.num_envs])  # (0.2.0 added the eval env's)",
    ),
    # --- the three generators set_rng_state restores (train/checkpoint.py)
    Restore(
        "  python random (in set_rng_state)", CKPT, 'random.setstate(_tuplify(state["python"]))'
    ),
    Restore("  numpy global (in set_rng_state)", CKPT, 'np.random.set_state(state["numpy"])'),
    Restore("  torch CPU (in set_rng_state)", CKPT, 'torch.set_rng_state(state["torch"])'),
    # --- what the restores above call: the replay's generator, each env's start draws
    Restore(
        "  replay RNG (in ReplayBuffer.load_state_dict)",
        "train/replay_buffer.py",
        'self.rng.bit_generator.state = state["rng"]',
    ),
    Restore(
        "  car draws (in TrackVectorEnv.set_rng_state)",
        "mjdrive/vector/env.py",
        'self.task.random[i].set_state(state["random"])',
    ),
    Restore(
        "  car episode counters (TrackVectorEnv)",
        "mjdrive/vector/env.py",
        "self.task.episodes[i] = episodes[i]",
    ),
    Restore(
        "  start draws (in TrackEnv.set_rng_state)",
        "mjdrive/gym.py",
        'task.random.set_state(state["random"])',
    ),
    Restore("  episode counter (TrackEnv)", "mjdrive/gym.py", "task._episodes = episodes"),
]

_CHECK_IMPORTS = """
import sys, mjdrive, mjdrive.models, mjdrive.train, mjdrive.train.run
from pathlib import Path
root = Path(sys.argv[1]).resolve()
for m in (mjdrive, mjdrive.models, mjdrive.train, mjdrive.train.run):
    where = Path(m.__file__).resolve()
    if root not in where.parents:
        sys.exit(f"{m.__name__} imports from {where}, not from the copy {root}")
    print(f"{m.__name__} imports from {where}")
"""


def checkout_files(root: Path) -> list[str]:
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=root,
        check=True,
        capture_output=True,
    ).stdout.decode()
    files = [f for f in out.split("\0") if f]
    return [f for f in files if not f.startswith(".venv/") and (root / f).is_file()]


def make_copy(root: Path, dest: Path) -> None:
    for rel in checkout_files(root):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)
    # What the editable install maps into the package (see the module docstring).
    for name in ("models", "train"):
        link = dest / "mjdrive" / name
        if (dest / name).is_dir() and not link.exists():
            link.symlink_to(Path("..") / name, target_is_directory=True)


def environment(copy: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(copy), *filter(None, [env.get("PYTHONPATH")])])
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def run_tests(copy: Path, tests: list[str]) -> tuple[int, set[str], float]:
    """Runs pytest in the copy; the ids of the tests that failed or errored."""
    report = copy / ".mutation-junit.xml"
    report.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}"]
    start = time.perf_counter()
    proc = subprocess.run(
        cmd + tests, cwd=copy, env=environment(copy), capture_output=True, text=True
    )
    seconds = time.perf_counter() - start
    failed = set()
    if report.is_file():
        for case in ET.parse(report).getroot().iter("testcase"):
            if case.find("failure") is not None or case.find("error") is not None:
                file = case.get("file") or case.get("classname", "").replace(".", "/") + ".py"
                failed.add(f"{Path(file).name}::{case.get('name')}")
    if proc.returncode not in (0, 1) and not failed:
        tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-15:])
        failed.add(f"<pytest exit {proc.returncode}: {tail}>")
    return proc.returncode, failed, seconds


def summarise(failed: set[str]) -> str:
    """``file::test`` names, parametrisations counted: ``test_x[2]`` for two failing ids."""
    counts = Counter(re.sub(r"\[.*\]$", "", name) for name in failed)
    return ", ".join(f"{n}[{c}]" if c > 1 else n for n, c in sorted(counts.items()))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--tests",
        nargs="+",
        default=DEFAULT_TESTS,
        help=f"pytest arguments (files, node ids, -m ...); default: {' '.join(DEFAULT_TESTS)}",
    )
    parser.add_argument("--only", nargs="+", default=[], help="restores whose name has one")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--list", action="store_true", help="list the restores and exit")
    args = parser.parse_args(argv)
    restores = [r for r in RESTORES if not args.only or any(o in r.name for o in args.only)]
    if args.list:
        for r in restores:
            print(f"{r.name:45s} {r.path}: {r.line}")
        return 0

    tmp = Path(tempfile.mkdtemp(prefix="mjdrive-resume-mutations-"))
    copy = tmp / "mjdrive"
    rows = []
    try:
        make_copy(ROOT, copy)
        originals = {r.path: (copy / r.path).read_text(encoding="utf-8") for r in restores}
        for r in restores:
            r.delete(originals[r.path])  # every restore is still where it was
        check = subprocess.run(
            [sys.executable, "-c", _CHECK_IMPORTS, str(copy)],
            cwd=copy,
            env=environment(copy),
            capture_output=True,
            text=True,
        )
        print(f"copy: {copy}\n{(check.stdout + check.stderr).strip()}")
        if check.returncode:
            return 2
        selection = " ".join(args.tests)
        rc, base_failed, seconds = run_tests(copy, args.tests)
        print(f"unmutated: pytest {selection}: exit {rc} in {seconds:.0f} s")
        if rc != 0:
            print(f"the unmutated copy fails: {summarise(base_failed) or 'no test ran'}")
            return 2
        for r in restores:
            target = copy / r.path
            target.write_text(r.delete(originals[r.path]), encoding="utf-8")
            try:
                rc, failed, seconds = run_tests(copy, args.tests)
            finally:
                target.write_text(originals[r.path], encoding="utf-8")
            caught = bool(failed) or rc != 0
            rows.append((r, caught, failed))
            print(f"  {r.name.strip()}: {'caught' if caught else 'SURVIVED'} ({seconds:.0f} s)")
    except ValueError as e:
        print(e)
        return 2
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    width = max(len(r.name) for r, _, _ in rows)
    print(f"\n| {'restore deleted':{width}s} | file | caught | by |")
    print(f"| {'-' * width} | --- | --- | --- |")
    for r, caught, failed in rows:
        by = summarise(failed) if failed else "-"
        print(f"| {r.name:{width}s} | {r.path} | {'yes' if caught else '**no**'} | {by} |")
    survived = [r.name.strip() for r, caught, _ in rows if not caught]
    print(f"\n{len(rows) - len(survived)} of {len(rows)} deletions caught", end="")
    print(f"; survived: {', '.join(survived)}" if survived else "")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
