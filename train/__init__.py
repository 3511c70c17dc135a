"""mjdrive.train: a torch DQN for the mjdrive track (paper eq. 1 and 9).

``mjdrive-train`` (:func:`mjdrive.train.dqn.main`) trains, ``mjdrive-eval``
(:func:`mjdrive.train.eval_cli.main`) evaluates; from Python::

    from mjdrive.train import TrainConfig, train, load_policy, evaluate_policy
    result = train(TrainConfig(track="oval", start="dynamic", max_episodes=2000))
    policy = load_policy(result["run_dir"] + "/best.pt")
    print(evaluate_policy(policy, track="oval", start="fixed", episodes=1))

See docs/TRAINING.md.
"""

import importlib

# Lazy attributes (PEP 562): `python -m mjdrive.train.dqn` must not find the module already
# imported by the package, and `import mjdrive.train` stays cheap.
_EXPORTS = {
    "Actor": "actor",
    "CheckpointError": "checkpoint",
    "Evaluator": "evaluator",
    "Learner": "learner",
    "LearnerDied": "session",
    "RunLogger": "logger",
    "UpdateBudget": "learner",
    "load_checkpoint": "checkpoint",
    "TrainConfig": "config",
    "train": "dqn",
    "evaluate_policy": "evaluate",
    "load_policy": "evaluate",
    "make_env": "evaluate",
    "QNetwork": "q_network",
    "sync_target": "q_network",
    "td_target": "q_network",
    "ReplayBuffer": "replay_buffer",
    "EpsilonSchedule": "schedules",
    "epsilon_eq9": "schedules",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
