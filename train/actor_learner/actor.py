"""The actor: steps the training vector env with epsilon-greedy actions into the replay buffer.

Each env keeps the epsilon of the episode it runs (eq. 9 is a function of the episode
number). Greedy actions come from one batched forward pass of the actor's Q-network: the
learner's own ``q_net`` in the synchronous loop, a local copy refreshed every
``--weight-sync-every`` updates in the actor-learner. Transitions enter the replay as 1-step
or, through :class:`NStepAccumulator`, n-step ones; ``done`` is *terminated* only, and an
episode's last ``next_obs`` is the final observation (``info["final_obs"]``), not the reset
one the vector env returns.

What an episode reports comes from the env's ``info``: its last step's info
(:attr:`Episode.info`) and, summed over the episode, every per-step reward term the env
reports as a numeric ``r_*`` key (:attr:`Episode.terms`; mjdrive's five terms of eq. 2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from mjdrive.train.agent.fast_paths import NumpyGreedy
from mjdrive.train.agent.n_step import NStepAccumulator
from mjdrive.train.agent.replay_buffer import ReplayBuffer

__all__ = ["Actor", "Episode"]


@dataclass
class Episode:
    """One finished training episode of env ``env``."""

    env: int
    info: dict
    """The env's info at the episode's last step (distance, collision, goal, sim_time...)."""
    ret: float
    """Undiscounted return, in the env's reward units."""
    terms: dict
    """Each reward term the env reports in ``info`` (a numeric key ``r_*``) summed over the
    episode, in the order the env first reported them."""
    length: int
    epsilon: float
    """The epsilon the episode ran with."""


#: Prefix of the per-step reward terms an env reports in ``info`` (mjdrive: eq. 2's five).
TERM_PREFIX = "r_"


def _is_term(name: str, value) -> bool:
    """A per-step reward term of a vector env's info: ``r_*`` with a numeric array."""
    return (
        name.startswith(TERM_PREFIX)
        and isinstance(value, np.ndarray)
        and value.ndim == 1
        and value.dtype.kind in "biuf"
    )


def _env_info(infos: dict, i: int) -> dict:
    """Env ``i``'s entries of a vector env's dict-of-arrays info."""
    out = {}
    for k, v in infos.items():
        mask = infos.get("_" + k)
        if not k.startswith("_") and (mask is None or mask[i]):
            out[k] = v[i]
    return out


class Actor:
    """Epsilon-greedy stepping of a ``SAME_STEP``-autoreset vector env into a replay buffer.

    Args:
        envs: the training vector env (:func:`mjdrive.train.actor_learner.envs.make_vector_env`).
        q_net: the Q-network that picks greedy actions (used in inference mode).
        replay: where transitions go.
        explore_rng: generator of the exploration draws (saved in checkpoints).
        n_step: bootstrap horizon; > 1 accumulates n-step returns.
        gamma: discount of the n-step returns.
        reward_scale: rewards are multiplied by this before they enter the replay.
        device: device of ``q_net``.
        numpy_greedy: pick greedy actions by numpy on views of ``q_net``'s CPU weights
            (:class:`~mjdrive.train.agent.fast_paths.NumpyGreedy`, the ``numpy_actor``
            switch: the actor-learner's, which need not repeat exactly).
    """

    def __init__(
        self,
        envs,
        q_net: torch.nn.Module,
        replay: ReplayBuffer,
        *,
        explore_rng: np.random.Generator,
        n_step: int = 1,
        gamma: float = 0.99,
        reward_scale: float = 1.0,
        device: torch.device | str = "cpu",
        numpy_greedy: bool = False,
    ) -> None:
        self.envs = envs
        self.q_net = q_net
        self.replay = replay
        self.explore_rng = explore_rng
        self.reward_scale = float(reward_scale)
        self.device = torch.device(device)
        self.numpy_greedy = bool(numpy_greedy)
        self._numpy = NumpyGreedy(q_net) if self.numpy_greedy else None
        self.n = int(envs.num_envs)
        self.n_actions = int(envs.single_action_space.n)
        self.obs_dim = int(np.prod(envs.single_observation_space.shape))
        self.n_step = NStepAccumulator(self.n, n_step, gamma) if n_step > 1 else None
        self.obs = np.zeros((self.n, self.obs_dim), dtype=np.float32)
        self.ep_ret = np.zeros(self.n)
        self.ep_terms: dict[str, np.ndarray] = {}
        """Per reward term (found in ``info``): its sum over each env's running episode."""
        self.ep_len = np.zeros(self.n, dtype=np.int64)
        self.ep_eps = np.zeros(self.n)

    def reset(self, eps: float) -> None:
        """Reset every env (a fresh episode each, with epsilon ``eps``)."""
        obs, _ = self.envs.reset()
        self.obs[:] = obs
        self.ep_ret[:] = 0.0
        for sums in self.ep_terms.values():
            sums[:] = 0.0
        self.ep_len[:] = 0
        self.ep_eps[:] = eps

    def greedy(self, obs: np.ndarray) -> np.ndarray:
        """``argmax_a Q(obs, a)`` for a batch of observations."""
        if self._numpy is not None:
            return self._numpy(obs)
        with torch.inference_mode():
            return self.q_net(torch.from_numpy(obs).to(self.device)).argmax(dim=1).cpu().numpy()

    def _add_terms(self, infos: dict, fin_info: dict, done: np.ndarray) -> None:
        """Add this step's reward terms (``r_*`` keys of ``info``) to the episode sums.

        An env that ended this step reports its last step's terms in ``final_info`` (its
        ``info`` entry is the reset's); an env that reports no term this step adds 0.
        """
        names = [k for k, v in infos.items() if _is_term(k, v)]
        names += [k for k, v in fin_info.items() if _is_term(k, v) and k not in names]
        for name in names:
            col = infos.get(name)  # this step's term; an ended episode's is in final_info
            if col is not None and "_" + name in infos:
                col = np.where(infos["_" + name], col, 0.0)
            if name in fin_info:
                m = done & fin_info.get("_" + name, True)
                fin = np.asarray(fin_info[name], dtype=np.float64)
                col = np.where(m, fin, 0.0 if col is None else col)
            if col is not None:
                if name not in self.ep_terms:
                    self.ep_terms[name] = np.zeros(self.n)
                self.ep_terms[name] += col

    def step(self) -> list[Episode]:
        """One epsilon-greedy step of every env; adds the transitions to the replay.

        Returns:
            The episodes that ended in this step, in env order (those envs are already
            reset; set their new epsilon with :attr:`ep_eps`).
        """
        n = self.n
        actions = self.explore_rng.integers(0, self.n_actions, size=n)
        exploit = self.explore_rng.random(n) >= self.ep_eps
        if exploit.any():
            actions[exploit] = self.greedy(self.obs)[exploit]
        next_obs, rewards, terminated, truncated, infos = self.envs.step(actions)
        rewards = np.asarray(rewards, dtype=np.float64)
        done = np.logical_or(terminated, truncated)
        final = np.asarray(next_obs, dtype=np.float32)
        fin_info: dict = infos.get("final_info", {}) if done.any() else {}
        if done.any():
            final = final.copy()
            for i in np.flatnonzero(done):
                final[i] = infos["final_obs"][i]
        self.ep_ret += rewards
        self.ep_len += 1
        self._add_terms(infos, fin_info, done)
        learn = rewards.astype(np.float32)
        if self.reward_scale != 1.0:
            learn = learn * self.reward_scale
        if self.n_step is None:
            self.replay.add(self.obs, actions, learn, final, terminated)
        else:
            ready = [
                t
                for i in range(n)
                for t in self.n_step.push(
                    i, self.obs[i], actions[i], learn[i], final[i], terminated[i], truncated[i]
                )
            ]
            if ready:
                self.replay.add(*(np.array(col) for col in zip(*ready, strict=True)))
        finished = []
        for i in np.flatnonzero(done):
            finished.append(
                Episode(
                    env=int(i),
                    info=_env_info(fin_info, i),
                    ret=float(self.ep_ret[i]),
                    terms={name: float(sums[i]) for name, sums in self.ep_terms.items()},
                    length=int(self.ep_len[i]),
                    epsilon=float(self.ep_eps[i]),
                )
            )
            self.ep_ret[i] = 0.0
            for sums in self.ep_terms.values():
                sums[i] = 0.0
            self.ep_len[i] = 0
        self.obs = np.array(next_obs, dtype=np.float32)
        return finished
