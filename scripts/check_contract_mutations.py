"""Do the tests catch a change of the benchmark's contract? One mutation at a time.

    .venv/bin/python scripts/check_contract_mutations.py [--tests tests/test_contract.py]
        [--only NAME ...] [--fail-fast] [--keep] [--list]

Copies the checkout (``git ls-files``: tracked files and untracked ones git does not ignore,
so no ``.venv``) to a temporary folder, checks that the selected tests pass there, then for
each mutation below edits one line of the copy (a reward default of eq. 2, the stall rule,
the jitter, the start draw, the time limit, the control step; in ``mjdrive/suite/track.py``,
``mjdrive/rules.py`` and ``mjdrive/vector/env.py``), runs the tests in the copy with
this interpreter and prints which tests failed. A mutation no test fails is a hole in the
tests.

The copy's own ``mjdrive`` is imported, not this checkout's editable install: the copy's
root goes first on ``PYTHONPATH`` and, since the editable finder maps ``mjdrive.models`` and
``mjdrive.train`` to this checkout's ``models/`` and ``train/``, the copy links
``mjdrive/models`` and ``mjdrive/train`` to its own folders (found first, as the editable
finder is the last on ``sys.meta_path``). The script checks where all three import from
before it runs anything. ``PYTHONDONTWRITEBYTECODE`` is set, so no stale bytecode of a
same-size edit is ever reused.

The reward magnitudes and the jitter defaults are options of ``TrackTask``
(``mjdrive/suite/track.py``); ``STALL_DISTANCE``, ``BACKWARD_TOLERANCE`` and every rule that
uses them are in ``mjdrive/rules.py``, which the single env (N = 1) and the vector env (N
cars) both run; the vector env's own step count is in ``mjdrive/vector/env.py``.

Exit status: 0 if every mutation was caught, 1 if some survived, 2 if the unmutated copy
fails its tests or a mutation no longer applies.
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
TRACK = "mjdrive/suite/track.py"
RULES = "mjdrive/rules.py"
VENV = "mjdrive/vector/env.py"


@dataclass(frozen=True)
class Mutation:
    name: str
    path: str
    old: str
    new: str

    def apply(self, text: str) -> str:
        count = text.count(self.old)
        if count != 1:
            raise ValueError(f"{self.name}: {self.old!r} occurs {count} times in {self.path}")
        return text.replace(self.old, self.new)


MUTATIONS = [
    # --- the constants (mjdrive/suite/track.py; both paths read them)
    Mutation("goal reward 100 -> 50", TRACK, "GOAL_REWARD = 100.0", "GOAL_REWARD = 50.0"),
    Mutation(
        "collision -100 -> -50", TRACK, "COLLISION_PENALTY = -100.0", "COLLISION_PENALTY = -50.0"
    ),
    Mutation("checkpoint 5 -> 2.5", TRACK, "CHECKPOINT_REWARD = 5.0", "CHECKPOINT_REWARD = 2.5"),
    Mutation("recross -1 -> -2", TRACK, "RECROSS_PENALTY = -1.0", "RECROSS_PENALTY = -2.0"),
    Mutation("backward -0.1 -> -0.2", TRACK, "BACKWARD_PENALTY = -0.1", "BACKWARD_PENALTY = -0.2"),
    Mutation("time -0.01 -> -0.02", TRACK, "TIME_PENALTY = -0.01", "TIME_PENALTY = -0.02"),
    Mutation(
        "stall penalty = collision -> 0",
        TRACK,
        'self.rewards["collision_penalty"] if stall_penalty is None',
        "0.0 if stall_penalty is None",
    ),
    Mutation("STALL_DISTANCE 1.0 -> 0.05", RULES, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 0.05"),
    Mutation("STALL_DISTANCE 1.0 -> 1.5", RULES, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 1.5"),
    Mutation("stall time 5.0 -> 4.5", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 4.5"),
    Mutation("stall time 5.0 -> 6.0", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 6.0"),
    Mutation(
        "BACKWARD_TOLERANCE 0.02 -> 0.05",
        RULES,
        "BACKWARD_TOLERANCE = 0.02",
        "BACKWARD_TOLERANCE = 0.05",
    ),
    Mutation("lateral jitter 0.5 -> 0.25", TRACK, "LATERAL_JITTER = 0.5", "LATERAL_JITTER = 0.25"),
    Mutation("lateral jitter 0.5 -> 1.0", TRACK, "LATERAL_JITTER = 0.5", "LATERAL_JITTER = 1.0"),
    Mutation("yaw jitter 0.15 -> 0.075", TRACK, "YAW_JITTER = 0.15", "YAW_JITTER = 0.075"),
    Mutation("yaw jitter 0.15 -> 0.3", TRACK, "YAW_JITTER = 0.15", "YAW_JITTER = 0.3"),
    Mutation(
        "fixed start jittered by default",
        TRACK,
        "lateral_jitter = _DEFAULT_LATERAL_JITTER if dynamic_start else 0.0",
        "lateral_jitter = _DEFAULT_LATERAL_JITTER",
    ),
    Mutation(
        "time limit floor 60 s -> 30 s",
        TRACK,
        "max(60.0, track_obj.goal_s / 4.0)",
        "max(30.0, track_obj.goal_s / 4.0)",
    ),
    Mutation(
        "time limit 4 m/s -> 5 m/s",
        TRACK,
        "max(60.0, track_obj.goal_s / 4.0)",
        "max(60.0, track_obj.goal_s / 5.0)",
    ),
    Mutation(
        "control timestep 0.1 -> 0.2",
        TRACK,
        "_CONTROL_TIMESTEP = 0.1\n",
        "_CONTROL_TIMESTEP = 0.2\n",
    ),
    # --- the rules (mjdrive/rules.py; both paths run them) and the vector env's step count
    Mutation(
        "rules: rewards config copy",
        RULES,
        "self.rewards = dict(task.rewards)",
        "self.rewards = dict(task.rewards, checkpoint_reward=2.5)",
    ),
    Mutation(
        "rules: time term x2",
        RULES,
        'terms[4, rows] = r_rev, r["time_penalty"]',
        'terms[4, rows] = r_rev, 2 * r["time_penalty"]',
    ),
    Mutation(
        "rules: goal term x0.5",
        RULES,
        '_where(goal_now, r["goal_reward"], 0.0)',
        '_where(goal_now, 0.5 * r["goal_reward"], 0.0)',
    ),
    Mutation(
        "rules: collision term x0.5",
        RULES,
        '_where(hit, r["collision_penalty"], 0.0)',
        '_where(hit, 0.5 * r["collision_penalty"], 0.0)',
    ),
    Mutation(
        "rules: stall term x0.5",
        RULES,
        '_where(stall, r["stall_penalty"], r_col)',
        '_where(stall, 0.5 * r["stall_penalty"], r_col)',
    ),
    Mutation(
        "rules: checkpoint term x0.5",
        RULES,
        'r_cp + r["checkpoint_reward"]',
        'r_cp + 0.5 * r["checkpoint_reward"]',
    ),
    Mutation(
        "rules: recross term x2",
        RULES,
        'r_rev + r["recross_penalty"]',
        'r_rev + 2 * r["recross_penalty"]',
    ),
    Mutation(
        "rules: backward term x2",
        RULES,
        '0.0 + r["backward_penalty"]',
        '0.0 + 2 * r["backward_penalty"]',
    ),
    Mutation(
        "rules: backward tolerance 0.05",
        RULES,
        "ds < -BACKWARD_TOLERANCE",
        "ds < -0.05",
    ),
    Mutation(
        "rules: stall distance 0.05",
        RULES,
        "mark_old + STALL_DISTANCE",
        "mark_old + 0.05",
    ),
    Mutation(
        "rules: stall time - 0.5 s",
        RULES,
        "elapsed - last_time > self.stall_time",
        "elapsed - last_time > self.stall_time - 0.5",
    ),
    Mutation(
        "rules: jitter halved",
        RULES,
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter, task.yaw_jitter",
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter / 2, task.yaw_jitter / 2",
    ),
    Mutation(
        "rules: dynamic start on half the loop",
        RULES,
        "s = random.uniform(0.0, track.length)",
        "s = random.uniform(0.0, track.length / 2)",
    ),
    Mutation(
        "vector: truncation one step late",
        VENV,
        "truncated = self._steps >= self._step_limit",
        "truncated = self._steps > self._step_limit",
    ),
]

_CHECK_IMPORTS = """
import sys, mjdrive, mjdrive.models, mjdrive.train
from pathlib import Path
root = Path(sys.argv[1]).resolve()
for m in (mjdrive, mjdrive.models, mjdrive.train):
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


def run_tests(copy: Path, tests: list[str], fail_fast: bool) -> tuple[int, set[str], float]:
    """Runs pytest in the copy; the ids of the tests that failed or errored."""
    report = copy / ".mutation-junit.xml"
    report.unlink(missing_ok=True)
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}"]
    if fail_fast:
        cmd.append("-x")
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
        default=[],
        help="pytest arguments (files, node ids, -m ...); default: the default selection",
    )
    parser.add_argument("--only", nargs="+", default=[], help="mutations whose name has one")
    parser.add_argument("--fail-fast", action="store_true", help="stop each run at a failure")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args(argv)
    mutations = [m for m in MUTATIONS if not args.only or any(o in m.name for o in args.only)]
    if args.list:
        for m in mutations:
            print(f"{m.name:40s} {m.path}: {m.old!r} -> {m.new!r}")
        return 0

    tmp = Path(tempfile.mkdtemp(prefix="mjdrive-mutations-"))
    copy = tmp / "mjdrive"
    try:
        make_copy(ROOT, copy)
        originals = {m.path: (copy / m.path).read_text(encoding="utf-8") for m in mutations}
        for m in mutations:
            m.apply(originals[m.path])  # every mutation still applies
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
        selection = " ".join(args.tests) or "the default selection"
        rc, base_failed, seconds = run_tests(copy, args.tests, args.fail_fast)
        print(f"unmutated: pytest {selection}: exit {rc} in {seconds:.0f} s")
        if rc != 0:
            print(f"the unmutated copy fails: {summarise(base_failed)}")
            return 2
        rows = []
        for m in mutations:
            target = copy / m.path
            target.write_text(m.apply(originals[m.path]), encoding="utf-8")
            try:
                rc, failed, seconds = run_tests(copy, args.tests, args.fail_fast)
            finally:
                target.write_text(originals[m.path], encoding="utf-8")
            caught = bool(failed) or rc != 0
            rows.append((m, caught, failed))
            print(f"  {m.name}: {'caught' if caught else 'SURVIVED'} ({seconds:.0f} s)", flush=True)
    except ValueError as e:
        print(e)
        return 2
    finally:
        if args.keep:
            print(f"kept {tmp}")
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    width = max(len(m.name) for m, _, _ in rows)
    print(f"\n| {'mutation':{width}s} | file | caught | by |")
    print(f"| {'-' * width} | --- | --- | --- |")
    for m, caught, failed in rows:
        by = summarise(failed) if failed else "-"
        print(f"| {m.name:{width}s} | {m.path} | {'yes' if caught else '**no**'} | {by} |")
    survived = [m.name for m, caught, _ in rows if not caught]
    print(f"\n{len(rows) - len(survived)} of {len(rows)} mutations caught", end="")
    print(f"; survived: {', '.join(survived)}" if survived else "")
    return 1 if survived else 0


if __name__ == "__main__":
    sys.exit(main())
