"""Seed offsets of the envs a run and its evaluation use, in one place so they never collide.

A run with seed ``s`` trains on envs ``s + i`` (i = 0 .. num_envs - 1); every other env it or
the analysis makes is seeded ``s + OFFSET``, far clear of those and of each other.
"""

#: The periodic greedy evaluation from the fixed start.
FIXED_EVAL = 1_000_003
#: The ``--eval-starts`` evaluation from fixed points along the track.
EVAL_STARTS = 1_500_007
#: The generalisation cell of unseen start points.
UNSEEN_STARTS = 2_000_003
#: The generalisation cell of randomised episodes (friction, motor strength, range noise).
RANDOMIZED = 3_000_017
#: The generalisation cell of jittered fixed starts.
JITTERED_FIXED = 4_000_037
#: mjdrive-score's jittered fixed starts (mjdrive.benchmark).
SCORE_JITTERED = 5_000_011
#: mjdrive-score's unseen starts (mjdrive.benchmark).
SCORE_UNSEEN = 6_000_023
