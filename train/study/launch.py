"""The runs of a study: plan them, start each from its config file, run them locally.

Every run is the trainer started from a JSON file of its whole TrainConfig
(``OUT/runs/<run>.json``): ``mjdrive-train --config FILE`` the first time, and
``mjdrive-train --config FILE --resume OUT/runs/<run>`` whenever its folder already holds a
``checkpoint.pt`` (an interrupted, killed or retried run). Which of the two is decided when
the attempt starts, so a backend that retries a run (Ray) resumes it from its checkpoint.
The local backend runs one trainer process per run, at most ``jobs`` at once.
"""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from mjdrive.train.study.presets import StudyConfig, run_name
from mjdrive.train.study.summary import DONE

from mjdrive.provenance import now
from mjdrive.run_folder import write_json

__all__ = [
    "EXIT_INTERRUPTED",
    "TRAINER_BOOTSTRAP",
    "Job",
    "track_out",
    "plan_jobs",
    "attempt_argv",
    "mark_done",
    "run_jobs_local",
]

EXIT_INTERRUPTED = 130

#: How a local job starts the trainer: ``python -m mjdrive.train.dqn`` would put the working
#: directory first on ``sys.path``, and in a source checkout its ``mjdrive/`` folder (which
#: lacks the ``train`` subpackage the wheel maps in) would shadow the installed package.
TRAINER_BOOTSTRAP = (
    "import sys; sys.path[:] = [p for p in sys.path if p not in ('', '.')]; "
    "from mjdrive.train.dqn import main; sys.exit(main())"
)


@dataclass
class Job:
    """One run of the study and the outcome of its last attempt here."""

    name: str
    track: str
    protocol: str
    seed: int
    run_dir: Path
    log: Path
    config_file: Path
    skipped: bool = False
    resumed: bool = False
    returncode: int | None = None
    seconds: float = 0.0
    argv: list[str] = field(default_factory=list)
    proc: subprocess.Popen | None = None
    started: float = 0.0

    def record(self) -> dict:
        """What summary.json keeps of the job."""
        return {
            "run": self.name,
            "track": self.track,
            "skipped": self.skipped,
            "resumed": self.resumed,
            "returncode": self.returncode,
            "seconds": self.seconds,
            "command": shlex.join(["mjdrive-train", *self.argv]) if self.argv else None,
        }


def track_out(out: Path, study: StudyConfig, track: str) -> Path:
    """The output folder of one track: ``out`` itself for a one-track study, else
    ``out/<track name>``."""
    return out if len(study.tracks) == 1 else out / Path(track).stem


def plan_jobs(study: StudyConfig, out: Path, shared_machine: bool = False) -> list[Job]:
    """One job per (track, protocol, seed), its config file written; DONE runs are skipped.

    Args:
        study: the validated study.
        out: the study's output folder (absolute, so that every node resolves it alike).
        shared_machine: runs may train side by side on one machine (``--jobs`` above 1, or
            Ray): their configs get ``pin_learner`` False unless the study sets it, since
            every trainer would pin its learner to the same last core.
    """
    jobs = []
    for track in study.tracks:
        runs = track_out(out, study, track) / "runs"
        for protocol in study.protocols:
            for seed in range(study.first_seed, study.first_seed + study.seeds):
                name = run_name(protocol, seed)
                job = Job(
                    name,
                    track,
                    protocol,
                    seed,
                    runs / name,
                    runs / f"{name}.log",
                    runs / f"{name}.json",
                )
                runs.mkdir(parents=True, exist_ok=True)
                cfg = study.run_config(track, protocol, seed, str(runs)).to_dict()
                given = {**study.train, **study.protocol_train.get(protocol, {})}
                if shared_machine and "pin_learner" not in given:
                    cfg["pin_learner"] = False
                write_json(job.config_file, cfg)
                job.skipped = (job.run_dir / DONE).is_file()
                jobs.append(job)
    return jobs


def attempt_argv(job: Job) -> list[str]:
    """The trainer's arguments for this attempt of ``job`` (decided now, on this node).

    A folder with ``checkpoint.pt`` is resumed; one without (a run killed before its first
    checkpoint) is moved aside to ``<run>.stale-<time>``, so that the fresh run does not
    append to its CSVs. A resumed run gets the rest of its wall-time budget
    (:func:`remaining_wall_time`).
    """
    if not job.config_file.is_file():
        raise FileNotFoundError(
            f"{job.config_file} is not visible here; a study on several machines needs --out "
            "on storage every node mounts at the same path (docs/REPRODUCE.md)"
        )
    argv = ["--config", str(job.config_file)]
    job.resumed = (job.run_dir / "checkpoint.pt").is_file()
    if job.resumed:
        return argv + remaining_wall_time(job) + ["--resume", str(job.run_dir)]
    if job.run_dir.exists():
        stale = job.run_dir.with_name(f"{job.name}.stale-{time.strftime('%Y%m%d-%H%M%S')}")
        job.run_dir.rename(stale)
        print(
            f"[reproduce] {job.name}: no checkpoint.pt in the old run folder; moved it to "
            f"{stale} and starting fresh",
            flush=True,
        )
    return argv


def remaining_wall_time(job: Job) -> list[str]:
    """``--max-wall-time`` for resuming ``job``: what its run has left of the budget.

    The study's budget is per run and the trainer's ``--max-wall-time`` per process, so
    without this every resume of a stopped study would grant a run its whole budget again.
    The time used is the checkpoint's (cumulative over the run's processes; work after it
    is dropped on resume). Empty without a budget, or when the checkpoint cannot be read:
    the trainer then reports that itself.
    """
    from mjdrive.train.runs.checkpoint import CheckpointError, load_checkpoint

    budget = float(json.loads(job.config_file.read_text()).get("max_wall_time") or 0.0)
    if budget <= 0:
        return []
    try:
        used = float(load_checkpoint(job.run_dir / "checkpoint.pt")["counters"]["wall_time"])
    except (CheckpointError, KeyError, TypeError, ValueError):
        return []
    # a run at or past its budget gets a moment: it stops at its first step and is DONE
    return ["--max-wall-time", f"{max(budget - used, 0.001):.3f}"]


def log_header(job: Job, where: str) -> str:
    """The line that heads one attempt in the run's log."""
    return (
        f"\n# {now()} {'resume' if job.resumed else 'start'} ({where}): "
        f"{shlex.join(['mjdrive-train', *job.argv])}\n"
    )


def mark_done(job: Job) -> None:
    """Write ``DONE`` into the run folder: the trainer exited 0 (a stop criterion was met)."""
    write_json(
        job.run_dir / DONE,
        {
            "finished": now(),
            "returncode": 0,
            "seconds_this_attempt": job.seconds,
            "command": ["mjdrive-train", *job.argv],
        },
    )


def report_finish(job: Job) -> None:
    """Print how the attempt ended (with the log's tail when it failed)."""
    if job.returncode == 0:
        msg = "finished"
    elif job.returncode == EXIT_INTERRUPTED:
        msg = "interrupted (checkpoint written; rerun to resume)"
    else:
        msg = f"FAILED with exit code {job.returncode}; last lines of {job.log}:\n" + _tail(job.log)
    print(f"[reproduce] {job.name}: {msg} after {job.seconds:.0f} s", flush=True)


def _tail(path: Path, n: int = 15) -> str:
    try:
        lines = path.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return "  (no log)"
    return "\n".join("  " + line for line in lines[-n:])


def child_env() -> dict[str, str]:
    """The environment of a local trainer process: one BLAS thread, and this very package
    importable also from a source checkout."""
    env = dict(os.environ)
    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[var] = "1"
    root = str(Path(__file__).resolve().parents[2])
    if (Path(root) / "mjdrive").is_dir():
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
    return env


def _start(job: Job) -> None:
    job.argv = attempt_argv(job)
    log = open(job.log, "a", encoding="utf-8")  # noqa: SIM115 (closed in _finish)
    log.write(log_header(job, "local"))
    log.flush()
    job.started = time.monotonic()
    # a new session: a terminal Ctrl-C reaches only us, and we forward exactly one SIGINT
    job.proc = subprocess.Popen(
        [sys.executable, "-c", TRAINER_BOOTSTRAP, *job.argv],
        stdout=log,
        stderr=subprocess.STDOUT,
        stdin=subprocess.DEVNULL,
        env=child_env(),
        start_new_session=True,
    )
    job.proc._mjdrive_log = log  # type: ignore[attr-defined]
    print(
        f"[reproduce] {job.name}: {'resumed' if job.resumed else 'started'} "
        f"(pid {job.proc.pid}, log {job.log})",
        flush=True,
    )


def _finish(job: Job) -> None:
    assert job.proc is not None
    job.returncode = job.proc.returncode
    job.seconds = time.monotonic() - job.started
    job.proc._mjdrive_log.close()  # type: ignore[attr-defined]
    job.proc = None
    if job.returncode == 0:
        mark_done(job)
    report_finish(job)


def announce_skipped(jobs: list[Job]) -> None:
    """Print the jobs that already finished."""
    for j in jobs:
        if j.skipped:
            print(
                f"[reproduce] {j.name}: already finished ({j.run_dir / DONE}); skipped", flush=True
            )


def run_jobs_local(jobs: list[Job], n_parallel: int) -> bool:
    """Run the jobs as local processes, at most ``n_parallel`` at once.

    SIGINT / SIGTERM forward one SIGINT to every running trainer (they write a final
    checkpoint), start nothing new and return False once they have exited.

    Returns:
        False if interrupted, else True.
    """
    pending = [j for j in jobs if not j.skipped]
    announce_skipped(jobs)
    running: list[Job] = []
    state = {"signum": None}

    def handle(signum, frame):
        if state["signum"] is None:
            print(
                f"\n[reproduce] {signal.Signals(signum).name}: stopping the running "
                "trainers (they write a final checkpoint); rerun the same command to "
                "resume",
                file=sys.stderr,
                flush=True,
            )
        state["signum"] = signum
        for job in running:
            if job.proc is not None and job.proc.poll() is None:
                try:
                    job.proc.send_signal(signal.SIGINT)
                except ProcessLookupError:
                    pass

    old = {}
    for s in (signal.SIGINT, signal.SIGTERM):
        try:
            old[s] = signal.signal(s, handle)
        except ValueError:  # not the main thread
            pass
    try:
        while pending or running:
            while pending and len(running) < n_parallel and state["signum"] is None:
                job = pending.pop(0)
                _start(job)
                running.append(job)
            if state["signum"] is not None and not running:
                break
            time.sleep(0.2)
            for job in list(running):
                if job.proc is not None and job.proc.poll() is not None:
                    _finish(job)
                    running.remove(job)
    finally:
        for s, h in old.items():
            signal.signal(s, h)
    return state["signum"] is None


def map_local(fn, items: list, n_parallel: int) -> list:
    """``[fn(x) for x in items]``, in ``n_parallel`` spawned processes when worth it."""
    if len(items) > 1 and n_parallel > 1:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(
            max_workers=min(n_parallel, len(items)), mp_context=mp.get_context("spawn")
        ) as pool:
            return list(pool.map(fn, items))
    return [fn(x) for x in items]
