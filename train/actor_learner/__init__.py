"""Feeding the learner: the actor, the training envs, the sync and async loops."""
