"""Stable-Baselines3 on a Gymnasium ``VectorEnv`` such as ``mjdrive.vector.TrackVectorEnv``.

SB3 (2.9) takes only its own ``VecEnv``: handed a Gymnasium ``VectorEnv`` it raises "not a
Gymnasium environment". :class:`SB3VecEnv` is the thin translation::

    from stable_baselines3 import DQN
    from stable_baselines3.common.vec_env import VecMonitor
    from mjdrive.train.actor_learner.sb3_vec_env import SB3VecEnv
    from mjdrive.vector import TrackVectorEnv

    env = VecMonitor(SB3VecEnv(TrackVectorEnv(8, "dynamic_start", num_threads=2)))
    DQN("MlpPolicy", env).learn(100_000)

Discrete and continuous (``Box``) action spaces both work, so SB3's DQN, PPO, SAC and TD3
train on it. The wrapped env must autoreset in the SAME_STEP mode (``TrackVectorEnv`` does): SB3's
convention is the same, the observation after a done is the next episode's first, and the
ending one is in ``infos[i]["terminal_observation"]``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

try:
    from stable_baselines3.common.vec_env import VecEnv
except ImportError as e:  # pragma: no cover - depends on the install
    raise ImportError(
        "mjdrive.train.actor_learner.sb3_vec_env needs Stable-Baselines3; install it with "
        'pip install "mjdrive[bench]"'
    ) from e


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` that autoresets in SAME_STEP mode.

    Args:
        venv: The vector env, e.g. a ``TrackVectorEnv``. Closing the adapter closes it.

    Per-env ``infos[i]`` are plain dicts of Python scalars (the ``info`` arrays' row ``i``);
    on a done step they hold the ending step's info, ``terminal_observation`` and
    ``TimeLimit.truncated``, as SB3's ``DummyVecEnv`` reports them.

    Raises:
        ValueError: ``venv`` does not autoreset in SAME_STEP mode.
    """

    def __init__(self, venv):
        mode = getattr(venv, "metadata", {}).get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"SB3VecEnv needs a VectorEnv with autoreset_mode SAME_STEP, got {mode!r}; "
                "e.g. gymnasium.vector.SyncVectorEnv(..., autoreset_mode='SameStep')"
            )
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self):
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] or None
        obs, info = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = _rows(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        # (n,) for a Discrete action, (n, *shape) for a Box one such as the continuous ids'
        shape = (self.num_envs, *(self.action_space.shape or ()))
        self._actions = np.asarray(actions).reshape(shape)

    def step_wait(self):
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        dones = terminated | truncated
        infos = _rows(info, self.num_envs)
        if "final_info" in info:
            final = _rows(info["final_info"], self.num_envs)
            for i in np.flatnonzero(dones):
                self.reset_infos[i] = infos[i]
                infos[i] = final[i]
                infos[i]["terminal_observation"] = info["final_obs"][i]
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """A frame of every car (``render_mode="rgb_array"`` and ``render_env_index``)."""
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        frames, keep = [], getattr(self.venv, "render_env_index", 0)
        try:
            for i in range(self.num_envs):
                self.venv.render_env_index = i
                frames.append(self.venv.render())
        finally:
            self.venv.render_env_index = keep
        return frames

    # The cars share one env object: attributes and methods are the env's, per index.
    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.venv, attr_name)] * len(self._get_indices(indices))

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs):
        method = getattr(self.venv, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._get_indices(indices))


def _rows(info: dict, n: int) -> list[dict[str, Any]]:
    """Gymnasium's dict of ``(n,)`` arrays with ``_key`` masks -> ``n`` dicts of scalars."""
    rows: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info") or isinstance(value, dict):
            continue
        mask = info.get("_" + key)
        values = value.tolist() if isinstance(value, np.ndarray) else list(value)
        for i in range(n):
            if mask is None or mask[i]:
                rows[i][key] = values[i]
    return rows
