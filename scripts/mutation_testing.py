"""What ``check_contract_mutations.py`` and ``check_resume_mutations.py`` share: one mutation
at a time in a copy of the checkout, and which tests fail.

Copies the checkout (``git ls-files``: tracked files and untracked ones git does not ignore,
so no ``.venv``) to a temporary folder, checks that the selected tests pass there, then for
each mutation edits the copy (one substring replaced, or one whole line deleted; each must
occur exactly once), runs the tests in the copy with this interpreter, puts the file back
and prints which tests failed. A mutation no test fails is a hole in the tests.

The copy's own code is imported, not this checkout's editable install: the copy's root goes
first on ``PYTHONPATH`` and, since the editable finder maps ``mjdrive.models`` and
``mjdrive.train`` to this checkout's ``models/`` and ``train/``, the copy links
``mjdrive/models`` and ``mjdrive/train`` to its own folders (found first, as the editable
finder is the last on ``sys.meta_path``). ``main`` checks where the modules import from
before it runs anything. ``PYTHONDONTWRITEBYTECODE`` is set, so no stale bytecode of a
same-size edit is ever reused.

Exit status of ``main``: 0 if every mutation was caught, 1 if some survived, 2 if the copy
cannot be set up (or imports from elsewhere), the unmutated copy fails its tests or a
mutation no longer applies (its text does not occur exactly once: the code moved on).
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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


class NotFound(ValueError):
    """A mutation's text does not occur exactly once in its file."""


@dataclass(frozen=True)
class Mutation:
    """One edit of one file of the copy: ``apply(text)`` is the mutated text."""

    name: str
    path: str

    def apply(self, text: str) -> str:
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError


@dataclass(frozen=True)
class Replace(Mutation):
    """``old`` (a substring of ``path``, exactly once) becomes ``new``."""

    old: str
    new: str

    def apply(self, text: str) -> str:
        count = text.count(self.old)
        if count != 1:
            raise NotFound(f"{self.name.strip()}: {self.old!r} occurs {count} times in {self.path}")
        return text.replace(self.old, self.new)

    def describe(self) -> str:
        return f"{self.old!r} -> {self.new!r}"


@dataclass(frozen=True)
class DeleteLine(Mutation):
    """``line`` (stripped, a whole line of ``path``, exactly once) becomes ``pass``."""

    line: str

    def apply(self, text: str) -> str:
        lines = text.splitlines(keepends=True)
        hits = [i for i, ln in enumerate(lines) if ln.strip() == self.line]
        if len(hits) != 1:
            raise NotFound(
                f"{self.name.strip()}: the line {self.line!r} occurs {len(hits)} times in "
                f"{self.path} (expected once)"
            )
        old = lines[hits[0]]
        indent = old[: len(old) - len(old.lstrip())]
        lines[hits[0]] = f"{indent}pass  # deleted: {self.line}\n"
        return "".join(lines)

    def describe(self) -> str:
        return f"delete {self.line!r}"


_CHECK_IMPORTS = """
import sys, mjdrive, mjdrive.models, mjdrive.train, mjdrive.train.runs.build
from pathlib import Path
root = Path(sys.argv[1]).resolve()
for m in (mjdrive, mjdrive.models, mjdrive.train, mjdrive.train.runs.build):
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


def main(
    mutations: Sequence[Mutation],
    default_tests: Sequence[str],
    description: str,
    argv: list[str] | None = None,
) -> int:
    """The command line of a mutation script: ``description`` is its module docstring (its
    first paragraph is ``--help``'s), ``default_tests`` the pytest arguments without
    ``--tests`` (empty: pytest's default selection). Returns the exit status."""
    default_text = " ".join(default_tests) or "the default selection"
    parser = argparse.ArgumentParser(description=description.split("\n\n")[0])
    parser.add_argument(
        "--tests",
        nargs="+",
        default=list(default_tests),
        help=f"pytest arguments (files, node ids, -m ...); default: {default_text}",
    )
    parser.add_argument("--only", nargs="+", default=[], help="mutations whose name has one")
    parser.add_argument("--fail-fast", action="store_true", help="stop each run at a failure")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = parser.parse_args(argv)
    chosen = [m for m in mutations if not args.only or any(o in m.name for o in args.only)]
    if args.list:
        for m in chosen:
            print(f"{m.name:45s} {m.path}: {m.describe()}")
        return 0
    if not chosen:
        print(f"no mutation's name has any of {args.only}")
        return 2

    tmp = Path(tempfile.mkdtemp(prefix="mjdrive-mutations-"))
    copy = tmp / "mjdrive"
    rows = []
    try:
        make_copy(ROOT, copy)
        originals = {m.path: (copy / m.path).read_text(encoding="utf-8") for m in chosen}
        for m in chosen:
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
            print(f"the unmutated copy fails: {summarise(base_failed) or 'no test ran'}")
            return 2
        for m in chosen:
            target = copy / m.path
            target.write_text(m.apply(originals[m.path]), encoding="utf-8")
            try:
                rc, failed, seconds = run_tests(copy, args.tests, args.fail_fast)
            finally:
                target.write_text(originals[m.path], encoding="utf-8")
            caught = bool(failed) or rc != 0
            rows.append((m, caught, failed))
            state = "caught" if caught else "SURVIVED"
            print(f"  {m.name.strip()}: {state} ({seconds:.0f} s)", flush=True)
    except (OSError, subprocess.CalledProcessError) as e:
        print(f"cannot set up the copy: {e}")
        return 2
    except NotFound as e:
        print(f"{e}; update the list in {Path(sys.argv[0]).name}")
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
    survived = [m.name.strip() for m, caught, _ in rows if not caught]
    print(f"\n{len(rows) - len(survived)} of {len(rows)} mutations caught", end="")
    print(f"; survived: {', '.join(survived)}" if survived else "")
    return 1 if survived else 0
