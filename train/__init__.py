"""mjdrive.train: a torch DQN for the mjdrive track (paper eq. 1 and 9).

``mjdrive-train`` (:func:`mjdrive.train.dqn.main`) trains, ``mjdrive-eval``
(:func:`mjdrive.train.policies.eval_command.main`) evaluates; from Python::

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
    "Actor": "actor_learner.actor",
    "CheckpointError": "runs.checkpoint",
    "Evaluator": "policies.training_eval",
    "Learner": "agent.learner",
    "LearnerDied": "runs.session",
    "RunLogger": "runs.logger",
    "UpdateBudget": "agent.learner",
    "load_checkpoint": "runs.checkpoint",
    "TrainConfig": "config",
    "train": "dqn",
    "evaluate_policy": "policies.torch_policy",
    "load_policy": "policies.torch_policy",
    "make_env": "policies.torch_policy",
    "QNetwork": "agent.q_network",
    "sync_target": "agent.learner",
    "td_target": "agent.learner",
    "ReplayBuffer": "agent.replay_buffer",
    "EpsilonSchedule": "agent.schedules",
    "epsilon_eq9": "agent.schedules",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f".{_EXPORTS[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(list(globals()) + __all__)
