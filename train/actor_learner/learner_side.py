"""The actor-learner's learner side: a loop of gradient updates in a process or a thread.

:func:`learner_loop` does the updates the actor allows (``Control.updates_due``) and no more,
so the update-to-data ratio of the config holds; it publishes the Q-network weights every
``--weight-sync-every`` updates (and when it has caught up and waited for data a while), adds
its loss and Q statistics to :class:`Control`, and answers snapshot requests (its full state
for a checkpoint) between two updates. :func:`process_main` is the learner process's entry
point. The actor's handle on it:
:class:`~mjdrive.train.actor_learner.learner_worker.LearnerWorker`.
"""

from __future__ import annotations

import io
import os
import queue
import signal
import time
import traceback

import torch
from mjdrive.train.actor_learner.affinity import pin_this_thread
from mjdrive.train.actor_learner.shared import Control, SharedReplayBuffer, SharedWeights
from mjdrive.train.agent.learner import Learner
from mjdrive.train.config import TrainConfig

__all__ = ["learner_loop", "process_main", "pack", "unpack", "POLL_S", "IDLE_PUBLISH_S"]

#: Seconds a side sleeps between two looks at the other's progress.
POLL_S = 2e-4
#: Seconds a caught-up learner waits for data before it hands over weights younger than
#: ``--weight-sync-every`` updates: the actor has paused (an episode end, an evaluation, a
#: checkpoint). In the steady state of a run the actor sets the pace, the learner catches up
#: after every update, and taking a hand-over each time costs the actor time.
IDLE_PUBLISH_S = 5e-3


def pack(learner: Learner, replay: SharedReplayBuffer) -> bytes:
    """The learner's state and the replay's sampling state, as bytes (``torch.save``)."""
    buf = io.BytesIO()
    torch.save({"learner": learner.state_dict(), "buffer_rng": replay.rng.bit_generator.state}, buf)
    return buf.getvalue()


def unpack(data: bytes) -> dict:
    """The inverse of :func:`pack`."""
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
            out.put(("snapshot", req, pack(learner, replay)))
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


def process_main(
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
    """Entry point of the learner process (spawned): pin, build the learner from the
    state the actor sent, run :func:`learner_loop`; an error goes to ``out``."""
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
        snap = unpack(state.numpy().tobytes())
        learner.load_state_dict(snap["learner"], source="the actor's learner state")
        replay.rng.bit_generator.state = snap["buffer_rng"]
        learner_loop(cfg, learner, replay, ctl, weights, out, parent_pid, policy_weights)
    except BaseException:
        out.put(("error", 0, traceback.format_exc()))
        raise
