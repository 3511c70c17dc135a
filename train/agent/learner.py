"""The DQN learner: online and target Q-networks, Adam, the TD loss, lr schedule, target sync.

What SB3's ``dqn.py`` holds and nothing else: ``update(batch)`` takes one minibatch of numpy
arrays (as :meth:`ReplayBuffer.sample` returns it) and does one gradient step on the eq. 1
target (plain or Double DQN, Huber or MSE). It neither samples nor steps envs, so the
synchronous loop and the actor-learner share it unchanged. :class:`UpdateBudget` counts how
many updates the config's update-to-data ratio allows for the env steps collected so far.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from mjdrive.train.agent.q_network import QNetwork, sync_target, td_target
from mjdrive.train.agent.schedules import linear_lr
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import CheckpointError, check_compatible, load_checkpoint

__all__ = ["Learner", "UpdateBudget", "clip_grad_norm"]


class Learner:
    """``q_net``, ``q_net_target`` and the optimiser of one run, and its gradient step.

    Args:
        cfg: the run's configuration (network widths, lr and its decay, gamma, n-step, loss,
            Double DQN, gradient clipping, target period and tau).
        obs_dim: observation length.
        n_actions: number of discrete actions.
        device: torch device of the networks.

    Attributes:
        updates: gradient updates done so far (restored by :meth:`load_state_dict`).
    """

    def __init__(
        self, cfg: TrainConfig, obs_dim: int, n_actions: int, device: torch.device | str = "cpu"
    ) -> None:
        self.cfg = cfg
        self.device = torch.device(device)
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        self.q_net = QNetwork(obs_dim, n_actions, cfg.hidden).to(self.device)
        self.q_net_target = QNetwork(obs_dim, n_actions, cfg.hidden).to(self.device)
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        self.q_net_target.requires_grad_(False)
        self.q_net_policy: QNetwork | None = None  # the --policy-ema average
        if cfg.policy_ema > 0:
            self.q_net_policy = copy.deepcopy(self.q_net).requires_grad_(False)
        try:
            self.optimizer = torch.optim.Adam(self.q_net.parameters(), lr=cfg.lr, fused=True)
        except (RuntimeError, TypeError, ValueError):  # no fused kernel for this device
            self.optimizer = torch.optim.Adam(self.q_net.parameters(), lr=cfg.lr)
        self._params = list(self.q_net.parameters())  # the update's grads, looked up once
        self.td_loss = F.smooth_l1_loss if cfg.loss == "huber" else F.mse_loss  # chosen once
        self.discount = cfg.gamma**cfg.n_step
        self.updates = 0
        self._loss_sum = torch.zeros((), device=self.device)
        self._q_sum = torch.zeros((), device=self.device)
        self._n_stats = 0

    # --- the gradient step ------------------------------------------------------------------
    def set_lr(self, env_steps: int, fine_tune: bool = False) -> float:
        """Set the learning rate of the decay schedule at ``env_steps`` (at most
        ``fine_tune_lr`` in the fine-tuning phase); returns it."""
        cfg = self.cfg
        lr = linear_lr(
            env_steps,
            lr=cfg.lr,
            lr_final=cfg.lr_final,
            start=cfg.lr_decay_start,
            steps=cfg.lr_decay_steps,
        )
        if fine_tune and cfg.fine_tune_lr > 0:
            lr = min(lr, cfg.fine_tune_lr)
        for group in self.optimizer.param_groups:
            group["lr"] = lr
        return lr

    @property
    def policy_net(self) -> QNetwork:
        """The network the run evaluates and keeps: the ``--policy-ema`` average, or the
        online network when that is off."""
        return self.q_net if self.q_net_policy is None else self.q_net_policy

    @property
    def lr(self) -> float:
        """The current learning rate."""
        return float(self.optimizer.param_groups[0]["lr"])

    def update(
        self, batch: dict, env_steps: int | None = None, fine_tune: bool = False
    ) -> dict[str, torch.Tensor]:
        """One gradient step on ``batch``; syncs the target every ``target_update_interval``.

        Args:
            batch: ``obs, actions, rewards, next_obs, dones`` numpy arrays
                (:meth:`ReplayBuffer.sample`).
            env_steps: env steps collected so far; sets the lr when a decay or a
                ``fine_tune_lr`` is configured.
            fine_tune: the run is in its fine-tuning phase (``fine_tune_lr`` applies).

        Returns:
            ``{"loss": ..., "q_mean": ...}`` as 0-d tensors on the learner's device (no
            host sync; call ``.item()`` when you need the numbers).
        """
        cfg = self.cfg
        if (cfg.lr_decay_steps or cfg.fine_tune_lr) and env_steps is not None:
            self.set_lr(env_steps, fine_tune)
        if not (cfg.flush_denormal and self.device.type == "cpu"):
            return self._update(batch)
        torch.set_flush_denormal(True)  # this thread only; off again for the env's physics
        try:
            return self._update(batch)
        finally:
            torch.set_flush_denormal(False)

    def _update(self, batch: dict) -> dict[str, torch.Tensor]:
        cfg, dev = self.cfg, self.device
        obs_t = torch.from_numpy(batch["obs"]).to(dev, non_blocking=True)
        act_t = torch.from_numpy(batch["actions"]).to(dev, non_blocking=True)
        rew_t = torch.from_numpy(batch["rewards"]).to(dev, non_blocking=True)
        nobs_t = torch.from_numpy(batch["next_obs"]).to(dev, non_blocking=True)
        done_t = torch.from_numpy(batch["dones"]).to(dev, non_blocking=True)
        y = td_target(
            self.q_net, self.q_net_target, rew_t, nobs_t, done_t, self.discount, cfg.double_dqn
        )
        q = self.q_net(obs_t).gather(1, act_t.unsqueeze(1)).squeeze(1)
        loss = self.td_loss(q, y)
        for p in self._params:  # zero_grad(set_to_none=True) without the optimiser's loop
            p.grad = None
        loss.backward()
        if cfg.max_grad_norm > 0:
            clip_grad_norm(self._params, cfg.max_grad_norm)
        self.optimizer.step()
        if self.q_net_policy is not None:
            sync_target(self.q_net, self.q_net_policy, cfg.policy_ema)
        self.updates += 1
        if self.updates % cfg.target_update_interval == 0:
            sync_target(self.q_net, self.q_net_target, cfg.tau)
        stats = {"loss": loss.detach(), "q_mean": q.detach().mean()}
        self._loss_sum += stats["loss"]
        self._q_sum += stats["q_mean"]
        self._n_stats += 1
        return stats

    def take_stats(self) -> dict | None:
        """Mean loss and Q since the last call (``None`` if no update since), then reset."""
        if not self._n_stats:
            return None
        out = {
            "loss": (self._loss_sum / self._n_stats).item(),
            "q_mean": (self._q_sum / self._n_stats).item(),
            "n": self._n_stats,
        }
        self._loss_sum.zero_()
        self._q_sum.zero_()
        self._n_stats = 0
        return out

    # --- persistence ------------------------------------------------------------------------
    def state_dict(self) -> dict:
        """``q_net``, ``q_net_target``, ``optimizer`` state dicts and ``updates``: a copy (the
        optimiser's own state dict shares its moment tensors with the live optimiser)."""
        state = {
            "q_net": self.q_net.state_dict(),
            "q_net_target": self.q_net_target.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "updates": self.updates,
        }
        if self.q_net_policy is not None:
            state["q_net_policy"] = self.q_net_policy.state_dict()
        return copy.deepcopy(state)

    def load_state_dict(self, state: dict, source: str = "checkpoint") -> None:
        """Restore :meth:`state_dict` (``updates`` is optional, e.g. in an older checkpoint;
        without ``q_net_policy`` the ``--policy-ema`` average starts from ``q_net``).

        Raises:
            CheckpointError: the weights or optimiser state do not fit these networks.
        """
        try:
            self.q_net.load_state_dict(state["q_net"])
            self.q_net_target.load_state_dict(state["q_net_target"])
            self.optimizer.load_state_dict(state["optimizer"])
            if self.q_net_policy is not None:
                self.q_net_policy.load_state_dict(state.get("q_net_policy", state["q_net"]))
        except (RuntimeError, KeyError, ValueError) as exc:
            raise CheckpointError(
                f"{source} does not fit this run's networks ({exc}); resume "
                "with the settings it was trained with, or start a fresh "
                "run"
            ) from exc
        if "updates" in state:
            self.updates = int(state["updates"])

    def load_weights(self, path: str) -> None:
        """Copy the Q-network weights of a best.pt / checkpoint.pt into both networks
        (``--init-from``); the optimiser and the update count stay fresh.

        Raises:
            CheckpointError: missing file, no weights in it, or other widths / dims.
        """
        ckpt = load_checkpoint(path)
        check_compatible(
            path, ckpt, obs_dim=self.obs_dim, n_actions=self.n_actions, hidden=self.cfg.hidden
        )
        if "q_net" not in ckpt:
            raise CheckpointError(
                f"--init-from {path}: the file holds no 'q_net' weights; pass "
                "a best.pt or checkpoint.pt written by mjdrive-train"
            )
        try:
            self.q_net.load_state_dict(ckpt["q_net"])
        except (RuntimeError, KeyError, ValueError) as exc:
            raise CheckpointError(
                f"--init-from {path}: the weights do not fit this network "
                f"({exc}); use the --hidden it was trained with"
            ) from exc
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        if self.q_net_policy is not None:
            self.q_net_policy.load_state_dict(self.q_net.state_dict())


def clip_grad_norm(params: list[torch.Tensor], max_norm: float) -> None:
    """``torch.nn.utils.clip_grad_norm_(params, max_norm)``, bit for bit, for less CPU: the
    same per-tensor norms, total norm and clamped scale, without the per-call grouping of
    tensors by device, a sizeable part of a small update on one CPU core (measured in
    docs/notebook/2026-12-17-eq9-epsilon-after-a-traversal.md, "Throughput"). On other
    devices torch's own (foreach) version runs."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    if grads[0].device.type != "cpu":
        torch.nn.utils.clip_grad_norm_(params, max_norm)
        return
    total = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
    scale = torch.clamp(max_norm / (total + 1e-6), max=1.0)
    for g in grads:
        g.mul_(scale)


class UpdateBudget:
    """The update-to-data ratio: ``gradient_steps`` updates per ``train_freq`` env steps.

    Env steps count once learning may start (``learning_starts`` collected and the replay
    holds a batch and ``min(learning_starts, buffer_size)`` transitions), summed over the
    envs, so the ratio does not depend on ``--num-envs``. :attr:`due` is the total number of
    updates allowed so far; the synchronous loop does them at once, the actor-learner lets
    the learner run up to it.

    Args:
        cfg: the run's configuration.
        due: updates already allowed (a resumed run's update count).
        pending: env steps counted since the last training round (a resumed run's, so its
            rounds fall on the same env steps as the run that never stopped).
    """

    def __init__(self, cfg: TrainConfig, due: int = 0, pending: int = 0) -> None:
        self.cfg = cfg
        self.due = int(due)
        self.pending = int(pending)  # env steps since the last training round

    def ready(self, env_steps: int, replay_size: int) -> bool:
        """Whether learning may run at ``env_steps`` with ``replay_size`` transitions stored."""
        cfg = self.cfg
        return (
            env_steps >= cfg.learning_starts
            and replay_size >= cfg.batch_size
            and replay_size >= min(cfg.learning_starts, cfg.buffer_size)
        )

    def add(self, n_steps: int, env_steps: int, replay_size: int) -> int:
        """Count ``n_steps`` new env steps; returns how many more updates they allow."""
        if not self.ready(env_steps, replay_size):
            return 0
        self.pending += n_steps
        rounds, self.pending = divmod(self.pending, self.cfg.train_freq)
        new = rounds * self.cfg.gradient_steps
        self.due += new
        return new
