"""One trainer per run folder: an exclusive ``flock`` on ``<run>/.lock``.

Two trainers writing the same run folder would interleave their CSV rows and overwrite each
other's checkpoints. The lock is an advisory ``fcntl.flock`` held for the whole run: the kernel
drops it when the holding process dies, however it dies (SIGKILL, OOM killer, a node lost), so a
stale lock never blocks a ``--resume``, and no pid file has to be trusted or cleaned up. The
file only carries the holder's pid, host and start time, for the message a second trainer
gets. Where ``fcntl`` does not exist (Windows), runs are not locked.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not on Linux / macOS
    fcntl = None  # type: ignore[assignment]

__all__ = ["LOCK_FILE", "RunLockedError", "RunLock"]

#: The lock file inside the run folder.
LOCK_FILE = ".lock"


class RunLockedError(ValueError):
    """Another live process holds the run folder's lock."""


class RunLock:
    """Exclusive lock on a run folder (a context manager; re-entrant use is an error).

    Args:
        run_dir: the run folder; created if missing.
        purpose: what the holder does, shown to a refused second process.
    """

    def __init__(self, run_dir: str | os.PathLike, purpose: str = "mjdrive-train") -> None:
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / LOCK_FILE
        self.purpose = purpose
        self._fd: int | None = None

    def acquire(self) -> RunLock:
        """Take the lock or raise :class:`RunLockedError` at once (never waits).

        Raises:
            RunLockedError: a live process holds it; the message names its pid and host and
                what to do.
        """
        if self._fd is not None:
            raise RuntimeError(f"{self.path} is already locked by this RunLock")
        self.run_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:  # EWOULDBLOCK: held by a live process (maybe this one)
                holder = _read_holder(fd)
                os.close(fd)
                raise RunLockedError(
                    f"run folder {self.run_dir} is in use by another trainer ({holder}); wait "
                    "for it to finish or stop it (Ctrl-C, or kill -INT <pid>: it writes a final "
                    "checkpoint), then resume with --resume; or train under another --name"
                ) from None
        self._fd = fd
        info = (
            f"pid {os.getpid()} on {socket.gethostname()}, {self.purpose}, since "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')}\n"
        )
        try:  # best effort: the note is for the message a second process gets
            os.ftruncate(fd, 0)
            os.pwrite(fd, info.encode("utf-8"), 0)
        except OSError:
            pass
        return self

    def release(self) -> None:
        """Drop the lock (the file stays: deleting a lock file races with a new holder)."""
        if self._fd is None:
            return
        fd, self._fd = self._fd, None
        try:
            os.ftruncate(fd, 0)
        except OSError:  # a read-only or full disk must not hide the run's own error
            pass
        os.close(fd)  # closing the descriptor drops the flock

    @property
    def locked(self) -> bool:
        """Whether this object holds the lock."""
        return self._fd is not None

    def __enter__(self) -> RunLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:  # a lock object dropped unreleased frees its descriptor
        self.release()


def _read_holder(fd: int) -> str:
    try:
        text = os.pread(fd, 4096, 0).decode("utf-8", "replace").strip()
    except OSError:
        text = ""
    return text or "pid unknown"
