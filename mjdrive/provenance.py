"""Where a result came from: the code that produced it and the machine it ran on.

A study can span days, sessions and commits (a run stopped and resumed on newer code, one
protocol trained a day after the other), so every run folder and every study invocation
records the code (package version, and the git commit when mjdrive runs from a checkout) next
to the machine. Pure standard library: reading or writing it needs neither torch nor MuJoCo.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from ._version import __version__

__all__ = ["code_info", "machine_info", "now", "source_root"]

#: Packages whose versions the machine record lists.
VERSIONED = ("torch", "mujoco", "dm-control", "ray")


def now() -> str:
    """The local time, ISO 8601 with the offset."""
    return _dt.datetime.now().astimezone().isoformat(timespec="seconds")


def source_root() -> Path:
    """The folder above the ``mjdrive`` package: the repository root of a checkout or an
    editable install, ``site-packages`` of a wheel."""
    return Path(__file__).resolve().parent.parent


def _git(root: Path, *args: str) -> str | None:
    try:
        r = subprocess.run(
            ["git", "-C", str(root), *args],
            capture_output=True,
            text=True,
            timeout=10,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


def code_info(root: str | os.PathLike | None = None) -> dict:
    """The code: ``{"mjdrive": version, "git_commit": sha or None, "git_dirty": bool or
    None}``.

    The commit is read only when ``root`` (default :func:`source_root`) is itself a git
    checkout (it holds ``.git``), so that an installed wheel inside some other repository does
    not report that repository's commit. ``git_dirty``: tracked files differ from the commit.
    """
    root = Path(root) if root is not None else source_root()
    info: dict = {"mjdrive": __version__, "git_commit": None, "git_dirty": None}
    if not (root / ".git").exists():
        return info
    sha = _git(root, "rev-parse", "HEAD")
    if sha is None:
        return info
    info["git_commit"] = sha.strip()
    status = _git(root, "status", "--porcelain", "--untracked-files=no")
    info["git_dirty"] = None if status is None else bool(status.strip())
    return info


def machine_info() -> dict:
    """Platform, CPU count, python and the versions of torch, mujoco, dm-control and ray."""
    info: dict = {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "processor": platform.processor() or None,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
    }
    for pkg in VERSIONED:
        try:
            info[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            info[pkg] = None
    return info
