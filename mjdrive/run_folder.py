"""The run folder: what a training run writes, how it is written, and how it is read back.

One schema for the trainer (which writes), the plots and analysis tools (which read) and the
study (which aggregates). A run lives in ``runs/<name>/``::

    config.json        the TrainConfig of the run
    provenance.json    one record per start or resume: time, code (version, git commit), machine
    metrics.csv        one row per training episode (METRICS_COLUMNS)
    eval.csv           one row per greedy evaluation (EVAL_COLUMNS [+ EVAL_STARTS_COLUMNS]
                       [+ EVAL_PRIORITY_COLUMNS] [+ EVAL_TEST_COLUMNS])
    checkpoint.pt      the latest resumable state; best.pt the best greedy policy
    tb/                TensorBoard events

Every write goes through :func:`atomic_write_bytes` (a temporary file in the same folder,
fsync'ed, then ``os.replace``'d), so a crash never leaves a half-written file behind. Pure
Python and numpy: reading a run needs neither torch nor MuJoCo.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from mjdrive.rules import TERMS

CONFIG = "config.json"
METRICS = "metrics.csv"
EVAL = "eval.csv"
CHECKPOINT = "checkpoint.pt"
BEST = "best.pt"
#: The evaluated policy of the first greedy evaluation that completed the track (best.pt
#: moves on in fine-tuning; this one stays, for the first lap against the final one).
FIRST_TRAVERSAL = "first_traversal.pt"
TENSORBOARD = "tb"
PROVENANCE = "provenance.json"

#: metrics.csv: one row per training episode.
METRICS_COLUMNS = [
    "episode",
    "env_steps",
    "start_arc_length",
    "distance",
    "checkpoints",
    "collision",
    "goal",
    "return",
    *TERMS,  # the five reward terms of eq. 2, as the task reports them
    "sim_time",
    "epsilon",
    "wall_time",
]
#: eval.csv: one row per greedy evaluation from the fixed start.
EVAL_COLUMNS = [
    "episode",
    "env_steps",
    "distance",
    "completed",
    "completion_time_min",
    "return",
    "wall_time",
]
#: eval.csv columns added by ``--eval-starts N`` > 0.
EVAL_STARTS_COLUMNS = ["starts_distance", "starts_completed"]
#: eval.csv column added by ``--start-priority`` > 0: the failure arcs the training envs start
#: before after this evaluation (the window's; 0 before the first traversal).
EVAL_PRIORITY_COLUMNS = ["start_priority_arcs"]

#: eval.csv columns added by ``--eval-test-tracks N`` > 0 (a ``--track procgen`` run).
EVAL_TEST_COLUMNS = ["test_distance", "test_completed"]
#: metrics.csv of a run on another Gymnasium env (``--env-id``): these, then the env's
#: reward terms (its ``r_*`` info keys, summed over the episode) and the numeric info keys of
#: an episode's last step, in the order its first episode reported them, then
#: :data:`GYM_METRICS_TAIL`.
GYM_METRICS_HEAD = ["episode", "env_steps", "return", "length"]
GYM_METRICS_TAIL = ["epsilon", "wall_time"]
#: eval.csv of a run on another Gymnasium env: mean return and length of the greedy episodes.
GYM_EVAL_COLUMNS = ["episode", "env_steps", "return", "length", "wall_time"]

_UMASK = os.umask(0)
os.umask(_UMASK)


# ----------------------------------------------------------------------------- writing
def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (temp file in the same folder + ``os.replace``).

    On any failure (disk full, read-only folder) the temporary file is removed and the
    previous ``path``, if any, is left as it was.

    Raises:
        OSError: the write failed; its ``filename`` is ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual file mode
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as exc:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        if isinstance(exc, OSError):  # name the file it was for, not the temp (or nothing)
            raise OSError(exc.errno, exc.strerror or str(exc), str(path)) from exc
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Text version of :func:`atomic_write_bytes` (UTF-8)."""
    atomic_write_bytes(path, text.encode("utf-8"))


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Atomically write ``obj`` as indented JSON."""
    atomic_write_text(path, json.dumps(obj, indent=2, sort_keys=False) + "\n")


def format_cell(v: Any) -> Any:
    """A CSV cell: bools as 0/1, floats to 6 significant digits, non-finite floats blank."""
    if isinstance(v, (bool, np.bool_)):
        return int(v)
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else ""
    return v


class CsvWriter:
    """Append-only CSV with a fixed header; each row is flushed as it is written.

    Raises:
        ValueError: the file exists with other columns (e.g. ``--eval-starts`` changed on a
            resume).
    """

    def __init__(self, path: Path, columns: list[str]) -> None:
        self.path, self.columns = Path(path), list(columns)
        new = not self.path.exists() or self.path.stat().st_size == 0
        if not new:
            with open(self.path, newline="", encoding="utf-8") as f:
                header = next(csv.reader(f), [])
            if header != self.columns:
                raise ValueError(
                    f"{self.path} has the columns {header}, but this run writes {self.columns}; "
                    "an option that changes them (--eval-starts, --start-priority) cannot "
                    "change on --resume"
                )
        self.f = open(self.path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self.w = csv.writer(self.f)
        if new:
            self.w.writerow(self.columns)
            self.f.flush()

    def write(self, row: dict) -> None:
        """Append and flush one row.

        Raises:
            OSError: the write failed (disk full...); its ``filename`` is this CSV.
        """
        try:
            self.w.writerow([format_cell(row[c]) for c in self.columns])
            self.f.flush()
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from exc

    def sync(self) -> None:
        """fsync the rows written so far (before a checkpoint that counts them is written, so
        that even a power cut cannot leave a checkpoint ahead of its CSV)."""
        try:
            self.f.flush()
            os.fsync(self.f.fileno())
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from exc

    def close(self) -> None:
        try:
            self.f.close()
        except OSError as exc:  # a row the disk refused is still buffered
            raise OSError(exc.errno, exc.strerror or str(exc), str(self.path)) from exc


def truncate_csv(path: Path, max_episode: int) -> int:
    """Keep only rows with ``episode <= max_episode`` (atomic rewrite); returns rows kept.

    Used on resume, so that rows written after the checkpoint are dropped, not duplicated.
    """
    path = Path(path)
    if not path.exists():
        return 0
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return 0
    header, body = rows[0], rows[1:]
    col = header.index("episode")
    kept = [r for r in body if len(r) == len(header) and _episode(r[col]) <= max_episode]
    if len(kept) != len(body):
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(header)
        w.writerows(kept)
        atomic_write_text(path, buf.getvalue())
    return len(kept)


def _episode(cell: str) -> float:
    """A row's episode number; a cell cut short by a crash mid-write reads as infinity."""
    try:
        return int(cell)
    except ValueError:
        return math.inf


def remove_stale_temp_files(folder: str | os.PathLike) -> list[Path]:
    """Delete the temporary files that :func:`atomic_write_bytes` leaves when its process is
    killed mid-write (``.<name>.<random>.tmp``); returns the paths removed.

    Only safe while no other process writes to ``folder`` (the trainer holds the run lock).
    """
    removed = []
    for p in Path(folder).glob(".*.tmp"):
        if p.is_file():
            p.unlink(missing_ok=True)
            removed.append(p)
    return removed


# ----------------------------------------------------------------------------- reading
def read_columns(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Columns of a run CSV as float arrays (blank cells NaN, true/false 1/0); {} if missing."""
    path = Path(path)
    if not path.exists():
        return {}
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    if not rows:
        return {}
    header, body = rows[0], [r for r in rows[1:] if r]
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(header):
        values = []
        for r in body:
            cell = r[j].strip() if j < len(r) else ""
            if cell.lower() in ("true", "false"):
                values.append(float(cell.lower() == "true"))
                continue
            try:
                values.append(float(cell) if cell else math.nan)
            except ValueError:
                values.append(math.nan)
        cols[name] = np.asarray(values, dtype=float)
    return cols


def read_rows(path: str | os.PathLike) -> list[dict[str, str]]:
    """Rows of a run CSV as dicts of strings.

    Raises:
        FileNotFoundError: naming the file and what writes it.
    """
    try:
        with open(path, newline="", encoding="utf-8") as f:
            return list(csv.DictReader(f))
    except FileNotFoundError:
        raise FileNotFoundError(
            f"{path} not found: give a run folder written by mjdrive-train (it holds metrics.csv)"
        ) from None


def read_config(run_dir: str | os.PathLike) -> dict:
    """The run's ``config.json`` as a dict ({} if the run has none)."""
    path = Path(run_dir) / CONFIG
    if not path.exists():
        return {}
    return json.loads(path.read_text(encoding="utf-8"))


def read_provenance(run_dir: str | os.PathLike) -> list[dict]:
    """The run's ``provenance.json`` records, oldest first ([] if the run has none: runs
    written before 2026-12-17 evening)."""
    path = Path(run_dir) / PROVENANCE
    if not path.exists():
        return []
    return json.loads(path.read_text(encoding="utf-8")).get("sessions", [])


def append_provenance(run_dir: str | os.PathLike, record: dict, *, fresh: bool) -> None:
    """Add one start's record to ``provenance.json`` (``fresh``: the run starts over, so the
    records of an earlier run in this folder go)."""
    sessions: list[dict] = []
    if not fresh:
        try:
            sessions = read_provenance(run_dir)
        except (OSError, ValueError, AttributeError) as exc:  # informational: never stop a run
            sessions = [{"unreadable": f"the earlier provenance.json could not be read: {exc}"}]
    write_json(Path(run_dir) / PROVENANCE, {"sessions": [*sessions, record]})


def is_run_dir(path: str | os.PathLike) -> bool:
    """Whether ``path`` looks like a run folder (it holds a config.json or metrics.csv)."""
    path = Path(path)
    return path.is_dir() and ((path / CONFIG).exists() or (path / METRICS).exists())
