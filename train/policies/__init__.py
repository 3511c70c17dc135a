"""Trained policies: torch greedy policy, evaluation in training, mjdrive-eval, export, shipping."""
