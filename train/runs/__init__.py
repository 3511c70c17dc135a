"""The run folder: set-up, session counters, checkpoints and resume, the lock, the logs."""
