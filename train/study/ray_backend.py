"""``--backend ray``: every run of a study is a Ray task, retried when its worker dies.

A task trains one run in its worker process (``mjdrive.train.dqn.main`` with the run's
config file), with the CPUs and GPUs asked for per run. Its attempt is decided on the worker
(:func:`~mjdrive.train.study.launch.attempt_argv`): a retried task finds the run's
``checkpoint.pt`` and resumes from it, so a killed worker costs at most the episodes since the
last checkpoint, and the trainer truncates its CSVs to that checkpoint (no duplicate rows).
The run folders are written where the config files are, so ``--out`` must be a path every
node sees (a shared file system); a node that cannot see it fails the run with that message.
Ray is an optional extra: ``pip install "mjdrive[ray]"``.
"""

from __future__ import annotations

import os
import socket
import sys
import time
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from typing import Any

from mjdrive.train.study.launch import (
    Job,
    announce_skipped,
    attempt_argv,
    log_header,
    mark_done,
    report_finish,
)

__all__ = ["INSTALL_HINT", "import_ray", "check_reachable", "train_attempt", "RayBackend"]

INSTALL_HINT = 'pip install "mjdrive[ray]"'


def import_ray():
    """The ``ray`` module, or a clear error saying how to install it."""
    try:
        import ray
    except ImportError:
        raise ValueError(
            f"--backend ray needs Ray, which is not installed here: "
            f"{INSTALL_HINT} (on every node of the cluster)"
        ) from None
    return ray


def check_reachable(address: str) -> None:
    """Raise ValueError when a ``HOST:PORT`` (or ``ray://HOST:PORT``) address does not
    answer (``ray.init`` would wait for minutes); ``auto`` is left to Ray."""
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=10).close()
    except OSError as exc:
        raise ValueError(
            f"--address {address}: nothing answers at {host}:{port} ({exc}); "
            "start the cluster with `ray start --head` (docs/REPRODUCE.md), or "
            "leave --address out to start a local one"
        ) from None


def train_attempt(job: Job) -> dict:
    """The Ray task: one attempt of ``job`` in this worker process.

    Returns:
        ``returncode``, ``seconds``, ``resumed``, ``argv`` and ``node`` of the attempt.
    """
    from mjdrive.train.dqn import main as train_main

    job.argv = attempt_argv(job)
    where = f"ray, {socket.gethostname()}, pid {os.getpid()}"
    t0 = time.monotonic()
    with open(job.log, "a", encoding="utf-8") as log:
        log.write(log_header(job, where))
        log.flush()
        with redirect_stdout(log), redirect_stderr(log):
            job.returncode = int(train_main(list(job.argv)))
    job.seconds = time.monotonic() - t0
    if job.returncode == 0:
        mark_done(job)
    return {
        "returncode": job.returncode,
        "seconds": job.seconds,
        "resumed": job.resumed,
        "argv": job.argv,
        "node": where,
    }


class RayBackend:
    """Runs a study's jobs and maps on a Ray cluster (joined, or started here).

    Args:
        address: a cluster to join (``auto``, ``HOST:PORT`` or ``ray://HOST:10001``); None
            starts a local one with ``num_cpus`` CPUs.
        num_cpus: CPUs of the local cluster (ignored with ``address``).
        cpus_per_run: CPUs each run (and each generalisation task) reserves.
        gpus_per_run: GPUs each run reserves (fractions share a GPU).
        max_retries: how often Ray retries a run whose worker died.
    """

    def __init__(
        self,
        address: str | None,
        num_cpus: int,
        cpus_per_run: float = 1.0,
        gpus_per_run: float = 0.0,
        max_retries: int = 3,
    ) -> None:
        self.ray = import_ray()
        if address:
            check_reachable(address)
        self.address, self.num_cpus = address, num_cpus
        self.cpus_per_run, self.gpus_per_run = cpus_per_run, gpus_per_run
        self.max_retries = max_retries
        self._started = False

    def __enter__(self) -> RayBackend:
        if not self.ray.is_initialized():
            if self.address:
                self.ray.init(address=self.address)
            else:
                self.ray.init(num_cpus=self.num_cpus, include_dashboard=False)
            self._started = True
        res = self.ray.cluster_resources()
        print(
            f"[reproduce] ray: {len(self.ray.nodes())} node(s), {res.get('CPU', 0):g} CPUs, "
            f"{res.get('GPU', 0):g} GPUs; {self.cpus_per_run:g} CPU and "
            f"{self.gpus_per_run:g} GPU per run",
            flush=True,
        )
        return self

    def __exit__(self, *exc) -> None:
        if self._started:
            self.ray.shutdown()

    def _remote(self, fn: Callable, **options: Any):
        return self.ray.remote(fn).options(num_cpus=self.cpus_per_run, **options)

    def run(self, jobs: list[Job]) -> bool:
        """Train every job not yet DONE; returns False if interrupted (Ctrl-C)."""
        ray = self.ray
        announce_skipped(jobs)
        task = self._remote(train_attempt, num_gpus=self.gpus_per_run, max_retries=self.max_retries)
        refs = {task.remote(j): j for j in jobs if not j.skipped}
        for j in refs.values():
            print(f"[reproduce] {j.name}: submitted (log {j.log})", flush=True)
        pending = list(refs)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                self._collect(refs[done[0]], done[0])
        except KeyboardInterrupt:
            print(
                "\n[reproduce] interrupted: cancelling the running runs (they write a final "
                "checkpoint); rerun the same command to resume",
                file=sys.stderr,
                flush=True,
            )
            for ref in pending:
                ray.cancel(ref)
            ray.wait(pending, num_returns=len(pending), timeout=300)
            return False
        return True

    def _collect(self, job: Job, ref) -> None:
        try:
            result = self.ray.get(ref)
        except Exception as exc:  # noqa: BLE001 (a task error must not stop the others)
            job.returncode = 1
            print(f"[reproduce] {job.name}: FAILED on Ray: {exc}", file=sys.stderr, flush=True)
            return
        job.returncode, job.seconds = result["returncode"], result["seconds"]
        job.resumed, job.argv = result["resumed"], result["argv"]
        report_finish(job)

    def map(self, fn: Callable[[dict], Any], items: list[dict]) -> list:
        """``[fn(x) for x in items]`` as Ray tasks, in order."""
        task = self._remote(fn)
        return self.ray.get([task.remote(x) for x in items])
