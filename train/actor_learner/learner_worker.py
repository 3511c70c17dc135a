"""The actor's handle on the actor-learner's learner: start, allow, throttle, pull, snapshot.

:class:`LearnerWorker` runs :func:`~mjdrive.train.actor_learner.learner_side.learner_loop` in a
``"process"`` (spawned; :func:`~mjdrive.train.actor_learner.learner_side.process_main`) or a
``"thread"``, lets it do the updates the ratio allows, waits while it lags too far, pulls its
weights, asks it for snapshots (checkpoints) and watches that it lives. A learner that dies or
raises is seen at the actor's next step as :class:`LearnerDied` carrying the reason; the
worker never waits on a peer without a timeout and a liveness check.
"""

from __future__ import annotations

import copy
import os
import queue
import signal
import threading
import time
import traceback

import torch
from mjdrive.train.actor_learner.learner_side import (
    POLL_S,
    learner_loop,
    pack,
    process_main,
    unpack,
)
from mjdrive.train.actor_learner.shared import Control, SharedReplayBuffer, SharedWeights
from mjdrive.train.agent.learner import Learner
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.session import LearnerDied

__all__ = ["LearnerWorker", "learner_loop"]


class LearnerWorker:
    """The actor's handle on the learner running in a ``"process"`` or a ``"thread"``.

    Args:
        cfg: the run's configuration.
        learner: the learner to continue from (the thread backend updates this object; the
            process backend sends its state to a new process).
        replay: the shared replay the actor fills.
        backend: ``"process"`` or ``"thread"``.
        cores: the CPU cores of the learner process (``None``: any; see
            :mod:`mjdrive.train.actor_learner.affinity`).
    """

    def __init__(
        self,
        cfg: TrainConfig,
        learner: Learner,
        replay: SharedReplayBuffer,
        backend: str = "process",
        cores: frozenset[int] | None = None,
    ) -> None:
        self.cfg, self.learner, self.replay, self.backend = cfg, learner, replay, backend
        self.cores = cores
        self.ctl = Control()
        self.ctl.set("updates_done", learner.updates)
        self.ctl.set("lr", learner.lr)
        self.weights = SharedWeights(learner.q_net)
        self.weights.publish(learner.q_net)
        self.version = -1
        # the --policy-ema average, published beside the online weights for the evaluations
        self.policy_weights: SharedWeights | None = None
        if learner.q_net_policy is not None:
            self.policy_weights = SharedWeights(learner.q_net)
            self.policy_weights.publish(learner.policy_net)
        self._policy_version = -1
        self._policy_net: torch.nn.Module | None = None
        self._fine_tune = 0
        self.last_snapshot = unpack(pack(learner, replay))  # what a checkpoint holds so far
        self.error: str | None = None
        self._stats_seen = (0.0, 0.0, 0.0)
        self._req = 0
        self._proc = self._thread = None
        self._given_up = False
        if backend == "process":
            self._ctx = torch.multiprocessing.get_context("spawn")
            self._out = self._ctx.Queue()
        else:
            self._out = queue.Queue()

    # --- life cycle --------------------------------------------------------------------------
    def start(self) -> None:
        """Start the learner (a spawned process imports torch first: a few seconds)."""
        if self.backend == "process":
            # the learner's state travels in shared memory, not in the spawn arguments: a
            # child that dies before it has read its arguments (a script without a main
            # guard) would leave a start() writing more than a pipe holds blocked for ever
            packed = pack(self.learner, self.replay)
            state = torch.frombuffer(bytearray(packed), dtype=torch.uint8).share_memory_()
            self._proc = self._ctx.Process(
                target=process_main,
                name="mjdrive-learner",
                daemon=True,
                args=(
                    self.cfg.to_dict(),
                    self.learner.obs_dim,
                    self.learner.n_actions,
                    state,
                    self.replay,
                    self.ctl,
                    self.weights,
                    self._out,
                    os.getpid(),
                    self.policy_weights,
                    self.cores,
                ),
            )
            # started with SIGINT / SIGTERM ignored (kept across exec): a Ctrl-C reaches the
            # whole process group, and only the actor decides when the learner stops
            old = {}
            if threading.current_thread() is threading.main_thread():
                old = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
            try:
                self._proc.start()
            finally:
                for s, h in old.items():
                    signal.signal(s, h)
        else:
            self._thread = threading.Thread(
                target=self._thread_main, name="mjdrive-learner", daemon=True
            )
            self._thread.start()

    def wait_running(self, timeout: float = 600.0) -> float:
        """Wait until the learner loop runs (a spawned process imports torch and mjdrive
        first); returns the seconds waited.

        Raises:
            LearnerDied: it stopped, or did not start within ``timeout`` s.
        """
        t = time.perf_counter()
        while not self.ctl.get("running"):
            self.check()
            if time.perf_counter() - t > timeout:
                self._given_up = True
                self.close(timeout=1.0)
                raise LearnerDied(f"the learner did not start within {timeout:.0f} s")
            time.sleep(0.01)
        return time.perf_counter() - t

    def _thread_main(self) -> None:
        try:
            learner_loop(
                self.cfg,
                self.learner,
                self.replay,
                self.ctl,
                self.weights,
                self._out,
                policy_weights=self.policy_weights,
            )
        except BaseException:
            self._out.put(("error", 0, traceback.format_exc()))

    @property
    def pid(self) -> int | None:
        """The learner process's pid (``None`` for a thread)."""
        return self._proc.pid if self._proc is not None else None

    def alive(self) -> bool:
        """Whether the learner is running."""
        if self._given_up:
            return False
        if self._proc is not None:
            return self._proc.exitcode is None
        return self._thread is not None and self._thread.is_alive()

    def check(self) -> None:
        """Raise :class:`LearnerDied` (with the reason) if the learner stopped."""
        if not self.alive():
            raise LearnerDied(self.death_reason())

    def death_reason(self) -> str:
        """Why the learner stopped: its exit code or signal, and its traceback if any."""
        self._drain()
        if self._proc is not None:
            code = self._proc.exitcode
            how = (
                f"was killed by signal {signal.Signals(-code).name}"
                if code and code < 0
                else f"exited with code {code}"
            )
            what = f"the learner process (pid {self._proc.pid}) {how}"
            if not self.ctl.get("running") and not self.error:
                what += (
                    " before it started its loop (its error is above, on stderr). The learner "
                    "process is spawned: it imports the main module of the program again, so "
                    "a script that calls train() must do so under "
                    '`if __name__ == "__main__":`'
                )
        else:
            what = "the learner thread stopped"
        return what + (f":\n{self.error.rstrip()}" if self.error else "")

    def close(self, timeout: float = 5.0) -> None:
        """Tell the learner to stop and wait for it (a process is terminated after
        ``timeout`` s, then killed)."""
        self.ctl.set("stop", 1)
        if self._thread is not None:
            self._thread.join(timeout)
        if self._proc is not None:
            self._proc.join(timeout)
            if self._proc.exitcode is None:
                self._proc.terminate()
                self._proc.join(1.0)
            if self._proc.exitcode is None:
                self._proc.kill()
                self._proc.join(1.0)

    # --- the ratio ---------------------------------------------------------------------------
    def allow(self, updates_due: int, env_steps: int, fine_tune: bool = False) -> None:
        """Let the learner run up to ``updates_due`` updates (lr schedule at ``env_steps``,
        ``fine_tune_lr`` once ``fine_tune``)."""
        self.ctl.set("env_steps", env_steps)
        if fine_tune != bool(self._fine_tune):  # once per run: no write per step
            self._fine_tune = int(fine_tune)
            self.ctl.set("fine_tune", self._fine_tune)
        self.ctl.set("updates_due", updates_due)

    @property
    def updates_done(self) -> int:
        return self.ctl.get("updates_done")

    def throttle(self, max_lag: int, stop=None) -> float:
        """Wait while the learner is more than ``max_lag`` updates behind; returns the seconds
        waited. Returns early when ``stop.signum`` is set.

        Raises:
            LearnerDied: the learner stopped while we waited.
        """
        due = self.ctl.get("updates_due")
        if due - self.ctl.get("updates_done") <= max_lag:
            return 0.0
        t = time.perf_counter()
        while due - self.ctl.get("updates_done") > max_lag:
            self.check()
            if stop is not None and stop.signum is not None:
                break
            time.sleep(POLL_S)
        return time.perf_counter() - t

    # --- weights, statistics, snapshots ------------------------------------------------------
    def pull_weights(self, q_net: torch.nn.Module) -> bool:
        """Load the newest published weights into the actor's ``q_net``; whether it changed."""
        v = self.weights.pull(q_net, self.version)
        changed, self.version = v != self.version, v
        return changed

    def pull_policy(self, q_net: torch.nn.Module) -> torch.nn.Module:
        """The network to evaluate: ``q_net`` (the actor's copy of the online weights) with
        ``--policy-ema`` off, else a copy of it holding the newest published average."""
        if self.policy_weights is None:
            return q_net
        if self._policy_net is None:
            self._policy_net = copy.deepcopy(q_net)
        while True:  # until the copy is whole and current (a torn read is taken again)
            v = self.policy_weights.pull(self._policy_net, self._policy_version)
            if v == self.policy_weights.current:
                break
            self._policy_version = -1  # what we hold may be torn
            self.check()
            time.sleep(POLL_S)
        self._policy_version = v
        return self._policy_net

    def take_stats(self) -> dict | None:
        """Mean loss and Q of the updates published since the last call, or ``None``."""
        now = (self.ctl.get("loss_sum"), self.ctl.get("q_sum"), self.ctl.get("n_stats"))
        d = [a - b for a, b in zip(now, self._stats_seen, strict=True)]
        self._stats_seen = now
        if d[2] <= 0:
            return None
        return {"loss": d[0] / d[2], "q_mean": d[1] / d[2], "n": int(d[2])}

    @property
    def lr(self) -> float:
        return self.ctl.get("lr")

    def snapshot(self, timeout: float = 120.0) -> dict:
        """The learner's state now (``{"learner": state_dict, "buffer_rng": ...}``); if the
        learner is gone, the last one it gave, and before it runs, the one it starts from
        (see :attr:`last_snapshot`).

        Raises:
            LearnerDied: no answer within ``timeout`` s from a learner that is still alive.
        """
        if not self.alive() or not self.ctl.get("running"):
            return self.last_snapshot  # gone, or not started: its state is the one it got
        self._req += 1
        self.ctl.set("snapshot_req", self._req)
        t = time.perf_counter()
        while True:
            try:
                kind, req, data = self._out.get(timeout=0.05)
            except queue.Empty:
                if not self.alive():
                    return self.last_snapshot
                if time.perf_counter() - t > timeout:
                    self._given_up = True  # from now on: dead (a checkpoint takes the last)
                    self.close(timeout=1.0)
                    raise LearnerDied(
                        f"the learner did not answer a checkpoint request in {timeout:.0f} s"
                    ) from None
                continue
            if kind == "error":
                self.error = data
            elif req == self._req:
                self.last_snapshot = unpack(data)
                return self.last_snapshot

    def _drain(self) -> None:
        while True:
            try:
                kind, _, data = self._out.get_nowait()
            except (queue.Empty, OSError, ValueError):
                return
            if kind == "error":
                self.error = data
