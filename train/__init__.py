"""mjdrive.train: a torch DQN for the mjdrive track."""
