"""The DQN itself: the Q-network, the TD update, replay, n-step returns, schedules."""
