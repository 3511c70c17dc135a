"""``lint-imports`` over the package as installed: ``mjdrive`` with ``mjdrive.train`` inside it.

The wheel ships the top-level ``train/`` folder as ``mjdrive.train`` (``package-dir`` in
pyproject.toml), but import-linter finds a package's modules by walking its folder, and
``mjdrive/`` holds no ``train/``: run in the checkout, it would not see ``mjdrive.train`` at
all, and an ``import mjdrive.train.dqn`` in the core would read as an import of ``mjdrive``.
So this copies the Python files into the installed layout (``mjdrive/...``,
``mjdrive/train/...``) in a temporary folder and runs ``lint-imports`` there, with the
contracts of pyproject.toml's ``[tool.importlinter]``. Exit status: that of lint-imports.

    python .ci/lint_imports.py
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: source folder -> its place in the installed package (pyproject's [tool.setuptools.package-dir]).
LAYOUT = {ROOT / "mjdrive": Path("mjdrive"), ROOT / "train": Path("mjdrive") / "train"}


def main() -> int:
    lint = Path(sys.executable).with_name("lint-imports")
    with tempfile.TemporaryDirectory(prefix="mjdrive-imports-") as tmp:
        for src, dest in LAYOUT.items():
            for path in src.rglob("*.py"):
                target = Path(tmp) / dest / path.relative_to(src)
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(path, target)
        # lint-imports puts its working directory first on sys.path, so `mjdrive` is the copy.
        cmd = [str(lint) if lint.exists() else "lint-imports", "--no-cache"]
        proc = subprocess.run([*cmd, str(ROOT / "pyproject.toml")], cwd=tmp, env=os.environ)
        return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
