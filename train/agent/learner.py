"""The DQN update, top to bottom: the eq. 1 target, the TD loss, the gradient step, target sync.

What SB3's ``DQN.train()`` and CleanRL's ``dqn.py`` hold, in stock torch calls:
:func:`td_target` is eq. 1 (plain or Double DQN, the n-step discount ``gamma ** n``),
:meth:`Learner.update` one gradient step on one minibatch (Huber or MSE loss,
``zero_grad(set_to_none=True)``, ``backward``, ``clip_grad_norm_``, ``Adam.step``, the
``--policy-ema`` average, the target sync every ``target_update_interval`` updates: a hard copy
or a Polyak average by ``tau``). The update neither samples nor steps envs, so the synchronous
loop and the actor-learner share it unchanged. :class:`UpdateBudget` counts how many updates
the config's update-to-data ratio allows for the env steps collected so far.

The speed tricks (fused Adam, a leaner clip, a cached-layer forward, torch.compile,
flush-to-zero) replace single calls here when their switch is on; each is in
:mod:`mjdrive.train.agent.fast_paths`, and with every switch off
(:data:`~mjdrive.train.agent.fast_paths.REFERENCE`) the update is the stock one.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from mjdrive.train.agent import fast_paths
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.agent.schedules import linear_lr
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import CheckpointError, check_compatible, load_checkpoint
from torch import nn

__all__ = ["Learner", "UpdateBudget", "td_target", "sync_target"]


@torch.no_grad()
def td_target(
    q_net: nn.Module,
    q_net_target: nn.Module,
    rewards: torch.Tensor,
    next_obs: torch.Tensor,
    dones: torch.Tensor,
    gamma: float,
    double: bool,
) -> torch.Tensor:
    """The Bellman target ``y = r + gamma * (1 - done) * Q_target(s', a*)`` (eq. 1).

    Plain DQN takes ``a* = argmax_a Q_target(s', a)`` (i.e. ``max_a Q_target``); Double DQN
    (van Hasselt et al., 2016) selects ``a* = argmax_a Q_online(s', a)`` and evaluates it with
    the target network. With n-step returns ``r`` is the discounted sum of ``n`` rewards and
    ``gamma`` is ``gamma ** n`` (:class:`~mjdrive.train.agent.n_step.NStepAccumulator`).

    Args:
        q_net: online network (only used when ``double``).
        q_net_target: target network.
        rewards: ``(B,)`` rewards.
        next_obs: ``(B, obs_dim)`` next states.
        dones: ``(B,)`` 1.0 where the episode terminated (no bootstrap), else 0.0.
        gamma: discount factor of the bootstrap.
        double: Double DQN action selection.

    Returns:
        ``(B,)`` targets (no gradient).
    """
    next_q_target = q_net_target(next_obs)
    if double:
        next_actions = q_net(next_obs).argmax(dim=1, keepdim=True)
        next_q = next_q_target.gather(1, next_actions).squeeze(1)
    else:
        next_q = next_q_target.max(dim=1).values
    return rewards + gamma * (1.0 - dones) * next_q


@torch.no_grad()
def sync_target(q_net: nn.Module, q_net_target: nn.Module, tau: float = 1.0) -> None:
    """Move the target network toward the online one.

    ``tau = 1`` is a hard copy; ``0 < tau < 1`` is Polyak averaging
    ``target <- tau * online + (1 - tau) * target``.
    """
    if tau >= 1.0:
        q_net_target.load_state_dict(q_net.state_dict())
        return
    tgt = list(q_net_target.parameters())
    src = list(q_net.parameters())
    torch._foreach_mul_(tgt, 1.0 - tau)
    torch._foreach_add_(tgt, src, alpha=tau)
    for bt, bs in zip(q_net_target.buffers(), q_net.buffers(), strict=True):
        bt.copy_(bs)


#: The minibatch keys of :meth:`ReplayBuffer.sample`, in the order :meth:`Learner.td_loss`
#: takes them.
BATCH_KEYS = ("obs", "actions", "rewards", "next_obs", "dones")


class Learner:
    """``q_net``, ``q_net_target`` and the optimiser of one run, and its gradient step.

    Args:
        cfg: the run's configuration (network widths, lr and its decay, gamma, n-step, loss,
            Double DQN, gradient clipping, target period and tau, the speed switches).
        obs_dim: observation length.
        n_actions: number of discrete actions.
        device: torch device of the networks.

    Attributes:
        updates: gradient updates done so far (restored by :meth:`load_state_dict`).

    Raises:
        ValueError: ``compile_update`` and torch.compile cannot run here (the message says
            why and how to go on).
    """

    def __init__(
        self, cfg: TrainConfig, obs_dim: int, n_actions: int, device: torch.device | str = "cpu"
    ) -> None:
        self.cfg = cfg
        self.device = torch.device(device)
        self.obs_dim, self.n_actions = int(obs_dim), int(n_actions)
        net = fast_paths.CachedQNetwork if cfg.layer_cache else QNetwork
        self.q_net = net(obs_dim, n_actions, cfg.hidden).to(self.device)
        self.q_net_target = net(obs_dim, n_actions, cfg.hidden).to(self.device)
        self.q_net_target.load_state_dict(self.q_net.state_dict())
        self.q_net_target.requires_grad_(False)
        self.q_net_policy: QNetwork | None = None  # the --policy-ema average
        if cfg.policy_ema > 0:
            self.q_net_policy = copy.deepcopy(self.q_net).requires_grad_(False)
        self.optimizer = fast_paths.make_adam(self.q_net.parameters(), cfg.lr, cfg.fused_adam)
        self.discount = cfg.gamma**cfg.n_step  # n-step returns bootstrap n steps later
        self._params = list(self.q_net.parameters())
        self._loss = self.td_loss
        if cfg.compile_update:
            self._loss = fast_paths.compile_update(self.td_loss, self.device)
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

    def policy_ema_rate(self, fine_tune: bool = False) -> float:
        """The rate of the policy average: ``fine_tune_policy_ema`` in the fine-tuning phase
        when it is set, ``policy_ema`` otherwise."""
        cfg = self.cfg
        if fine_tune and cfg.fine_tune_policy_ema > 0:
            return cfg.fine_tune_policy_ema
        return cfg.policy_ema

    @property
    def policy_net(self) -> QNetwork:
        """The network the run evaluates and keeps: the ``--policy-ema`` average, or the
        online network when that is off."""
        return self.q_net if self.q_net_policy is None else self.q_net_policy

    @property
    def lr(self) -> float:
        """The current learning rate."""
        return float(self.optimizer.param_groups[0]["lr"])

    def td_loss(
        self,
        obs: torch.Tensor,
        actions: torch.Tensor,
        rewards: torch.Tensor,
        next_obs: torch.Tensor,
        dones: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The TD loss of one minibatch and the Q-values it was taken at: ``(loss, q)``."""
        target = td_target(
            self.q_net,
            self.q_net_target,
            rewards,
            next_obs,
            dones,
            self.discount,
            self.cfg.double_dqn,
        )
        q = self.q_net(obs).gather(1, actions.unsqueeze(1)).squeeze(1)
        if self.cfg.loss == "huber":
            return F.smooth_l1_loss(q, target), q
        return F.mse_loss(q, target), q

    def update(
        self, batch: dict, env_steps: int | None = None, fine_tune: bool = False
    ) -> dict[str, torch.Tensor]:
        """One gradient step on ``batch``; syncs the target every ``target_update_interval``.

        Args:
            batch: ``obs, actions, rewards, next_obs, dones`` numpy arrays
                (:meth:`ReplayBuffer.sample`).
            env_steps: env steps collected so far; sets the lr when a decay or a
                ``fine_tune_lr`` is configured.
            fine_tune: the run is in its fine-tuning phase (``fine_tune_lr`` and
                ``fine_tune_policy_ema`` apply).

        Returns:
            ``{"loss": ..., "q_mean": ...}`` as 0-d tensors on the learner's device (no
            host sync; call ``.item()`` when you need the numbers).
        """
        cfg = self.cfg
        if (cfg.lr_decay_steps or cfg.fine_tune_lr) and env_steps is not None:
            self.set_lr(env_steps, fine_tune)
        tensors = [
            torch.from_numpy(batch[k]).to(self.device, non_blocking=True) for k in BATCH_KEYS
        ]
        with fast_paths.flush_denormal(cfg.flush_denormal and self.device.type == "cpu"):
            loss, q = self._loss(*tensors)
            if cfg.fast_clip:
                fast_paths.zero_grad(self._params)
            else:
                self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            if cfg.max_grad_norm > 0 and cfg.fast_clip:
                fast_paths.clip_grad_norm(self._params, cfg.max_grad_norm)
            elif cfg.max_grad_norm > 0:
                torch.nn.utils.clip_grad_norm_(self.q_net.parameters(), cfg.max_grad_norm)
            self.optimizer.step()
            if self.q_net_policy is not None:
                sync_target(self.q_net, self.q_net_policy, self.policy_ema_rate(fine_tune))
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
            fast_paths.keep_implementation(
                self.optimizer, lambda: self.optimizer.load_state_dict(state["optimizer"])
            )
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
