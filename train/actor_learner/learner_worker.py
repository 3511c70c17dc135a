"""The actor-learner's learner side: a loop of gradient updates in a process or a thread.

:func:`learner_loop` does the updates the actor allows (``Control.updates_due``) and no more,
so the update-to-data ratio of the config holds; it publishes the Q-network weights every
``--weight-sync-every`` updates (and when it has caught up and waited for data a while), adds
its loss and Q statistics to :class:`Control`, and answers snapshot requests (its full state for a
checkpoint) between two updates. :class:`LearnerWorker` is the actor's handle: start, allow,
throttle, pull weights, snapshot, liveness, close. A learner that dies or raises is seen at the
actor's next step as :class:`LearnerDied` carrying the reason; the worker never waits on a
peer without a timeout and a liveness check.
"""

from __future__ import annotations

import copy
import io
import os
import queue
import signal
import threading
import time
import traceback

import torch
from mjdrive.train.actor_learner.affinity import pin_this_thread
from mjdrive.train.actor_learner.shared import Control, SharedReplayBuffer, SharedWeights
from mjdrive.train.agent.learner import Learner
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.session import LearnerDied

__all__ = ["LearnerWorker", "learner_loop"]

#: Seconds a side sleeps between two looks at the other's progress.
POLL_S = 2e-4
#: Seconds a caught-up learner waits for data before it hands over weights younger than
#: ``--weight-sync-every`` updates: the actor has paused (an episode end, an evaluation, a
#: checkpoint). In the steady state of a run the actor sets the pace, the learner catches up
#: after every update, and taking a hand-over each time costs the actor time.
IDLE_PUBLISH_S = 5e-3


def _pack(learner: Learner, replay: SharedReplayBuffer) -> bytes:
    buf = io.BytesIO()
    torch.save({"learner": learner.state_dict(), "buffer_rng": replay.rng.bit_generator.state}, buf)
    return buf.getvalue()


def _unpack(data: bytes) -> dict:
    return torch.load(io.BytesIO(data), map_location="cpu", weights_only=False)


def learner_loop(
    cfg: TrainConfig,
    learner: Learner,
    replay: SharedReplayBuffer,
    ctl: Control,
    weights: SharedWeights,
    out: queue.Queue,
    parent_pid: int | None = None,
    policy_weights: SharedWeights | None = None,
) -> None:
    """Update until ``ctl`` says stop (or the parent process is gone).

    Args:
        cfg: the run's configuration (batch size, ``weight_sync_every``).
        learner: the learner, restored to the state the run continues from.
        replay: the shared replay (read only here).
        ctl: shared counters and flags.
        weights: where the weights go for the actor.
        out: snapshot answers ``("snapshot", request, bytes)`` go here.
        parent_pid: in a process, the actor's pid (the loop ends when it is gone).
        policy_weights: where the ``--policy-ema`` average goes for the evaluations, if on.
    """
    every = cfg.weight_sync_every
    pub = (weights, policy_weights)
    weights.publish(learner.q_net)
    if policy_weights is not None:
        policy_weights.publish(learner.policy_net)
    published = learner.updates
    idle_since = None  # when the learner last caught up with the updates due
    ctl.set("running", 1)
    cpu0 = time.thread_time() - ctl.get("learner_cpu_s")
    while not ctl.get("stop"):
        req = ctl.get("snapshot_req")
        if req != ctl.get("snapshot_done"):
            out.put(("snapshot", req, _pack(learner, replay)))
            ctl.set("snapshot_done", req)
        # never sample a replay that cannot fill a batch (it would kill the learner)
        if learner.updates < ctl.get("updates_due") and replay.size >= cfg.batch_size:
            learner.update(
                replay.sample(cfg.batch_size),
                ctl.get("env_steps"),
                fine_tune=bool(ctl.get("fine_tune")),
            )
            ctl.set("updates_done", learner.updates)
            idle_since = None
            if learner.updates - published >= every:
                _publish(learner, *pub, ctl)
                published = learner.updates
                ctl.set("learner_cpu_s", time.thread_time() - cpu0)
            continue
        if idle_since is None:
            idle_since = time.perf_counter()
        elif published != learner.updates and time.perf_counter() - idle_since >= IDLE_PUBLISH_S:
            _publish(learner, *pub, ctl)  # caught up and the actor paused: hand over what we have
            published = learner.updates
            ctl.set("learner_cpu_s", time.thread_time() - cpu0)
        t = time.perf_counter()
        time.sleep(POLL_S)
        ctl.add("learner_wait_s", time.perf_counter() - t)
        if parent_pid is not None and os.getppid() != parent_pid:
            return


def _publish(
    learner: Learner, weights: SharedWeights, policy: SharedWeights | None, ctl: Control
) -> None:
    weights.publish(learner.q_net)
    if policy is not None:
        policy.publish(learner.policy_net)
    stats = learner.take_stats()
    if stats:
        ctl.add("loss_sum", stats["loss"] * stats["n"])
        ctl.add("q_sum", stats["q_mean"] * stats["n"])
        ctl.add("n_stats", stats["n"])
    ctl.set("lr", learner.lr)


def _process_main(
    cfg_dict: dict,
    obs_dim: int,
    n_actions: int,
    state: torch.Tensor,
    replay: SharedReplayBuffer,
    ctl: Control,
    weights: SharedWeights,
    out,
    parent_pid: int,
    policy_weights: SharedWeights | None,
    cores: frozenset[int] | None,
) -> None:
    """Entry point of the learner process (spawned)."""
    for s in (signal.SIGINT, signal.SIGTERM):  # the actor decides when to stop
        signal.signal(s, signal.SIG_IGN)
    try:
        from mjdrive.train.policies.torch_policy import resolve_device

        pin_this_thread(cores)  # before torch starts any thread of its own
        cfg = TrainConfig.from_dict(cfg_dict)
        device = resolve_device(cfg.device)
        if device.type == "cpu" and cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        learner = Learner(cfg, obs_dim, n_actions, device)
        snap = _unpack(state.numpy().tobytes())
        learner.load_state_dict(snap["learner"], source="the actor's learner state")
        replay.rng.bit_generator.state = snap["buffer_rng"]
        learner_loop(cfg, learner, replay, ctl, weights, out, parent_pid, policy_weights)
    except BaseException:
        out.put(("error", 0, traceback.format_exc()))
        raise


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
        self.last_snapshot = _unpack(_pack(learner, replay))  # what a checkpoint holds so far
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
            packed = _pack(self.learner, self.replay)
            state = torch.frombuffer(bytearray(packed), dtype=torch.uint8).share_memory_()
            self._proc = self._ctx.Process(
                target=_process_main,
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
                self.last_snapshot = _unpack(data)
                return self.last_snapshot

    def _drain(self) -> None:
        while True:
            try:
                kind, _, data = self._out.get_nowait()
            except (queue.Empty, OSError, ValueError):
                return
            if kind == "error":
                self.error = data
