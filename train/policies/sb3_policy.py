"""A Stable-Baselines3 model (``.zip``) as a greedy mjdrive policy, for ``mjdrive-score``.

Registered under the entry point ``mjdrive.policy_loaders:sb3``, so that
:func:`mjdrive.evaluation.load_policy` reads a ``.zip`` without the core importing torch. The
algorithm is read from the file (the policy class it saved and, for PPO / A2C, their
hyper-parameters), not guessed by trying each.
"""

from __future__ import annotations

import os

import numpy as np

from mjdrive.policy import Action, Policy

__all__ = ["SB3Policy", "load_policy"]

#: SB3 algorithms whose models this loader reads (the module name of the saved policy class).
ALGORITHMS = ("a2c", "dqn", "ppo", "sac", "td3", "ddpg")


class SB3Policy(Policy):
    """``model.predict(obs, deterministic=True)`` of a saved SB3 model, as ``obs -> action``.

    Args:
        path: the ``.zip`` SB3's ``model.save`` wrote.
        device: torch device of the model.
    """

    def __init__(self, path: str | os.PathLike, device: str = "cpu") -> None:
        try:
            import stable_baselines3 as sb3
            from stable_baselines3.common.save_util import load_from_zip_file
        except ImportError as exc:
            raise ValueError(
                "reading an SB3 model needs stable-baselines3: pip install 'mjdrive[bench]'"
            ) from exc
        if not os.path.isfile(path):
            raise ValueError(f"SB3 model {path} does not exist; write one with model.save(PATH)")
        try:
            data, _, _ = load_from_zip_file(str(path), device=device, load_data=True)
            algo = _algorithm(data)
        except Exception as exc:  # zipfile, pickle and SB3 raise their own types
            raise ValueError(
                f"{path} is not a Stable-Baselines3 model ({type(exc).__name__}: {exc}); "
                "save one with model.save(PATH)"
            ) from exc
        if algo not in ALGORITHMS:
            raise ValueError(f"{path}: SB3 algorithm {algo!r} is not one of {ALGORITHMS}")
        self.model = getattr(sb3, algo.upper()).load(str(path), device=device)
        self.algorithm = algo.upper()
        self.discrete = self.model.action_space.__class__.__name__ == "Discrete"
        self.path = str(path)

    def __call__(self, obs: np.ndarray) -> Action:
        action, _ = self.model.predict(np.asarray(obs, dtype=np.float32), deterministic=True)
        return int(action) if self.discrete else np.asarray(action, dtype=np.float64)


def _algorithm(data: dict) -> str:
    """The algorithm that saved ``data``: its policy module (``stable_baselines3.dqn.policies``),
    or for the actor-critic policies PPO and A2C share, PPO's own hyper-parameters."""
    module = data["policy_class"].__module__.split(".")[1]
    if module != "common":
        return module
    return "ppo" if "clip_range" in data else "a2c"


def load_policy(path: str, device: str = "cpu") -> SB3Policy:
    """The ``mjdrive.policy_loaders:sb3`` entry point."""
    return SB3Policy(path, device)
