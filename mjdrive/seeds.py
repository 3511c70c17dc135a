"""Seed offsets of the envs a run and its evaluation use, in one place so they never collide.

A run with seed ``s`` trains on envs ``s + i`` (i = 0 .. num_envs - 1); every other env it or
the analysis makes is seeded ``s + OFFSET``, far clear of those and of each other. The
procedural tracks' generator seeds (the train and test splits) are at the end.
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
#: The ``--eval-test-tracks`` evaluation on test tracks of a procgen run (``--track procgen``).
TEST_TRACKS_EVAL = 7_000_003

# Procedural tracks (mjdrive.procedural_set): generator seeds, not env seeds. Training track
# i of a split is made from seed PROCGEN_TRAIN + i, test track i from PROCGEN_TEST + i, for
# i < PROCGEN_SPLIT_SIZE, so no test track is ever a training track.
#: Generator seed of training track 0.
PROCGEN_TRAIN = 0
#: Generator seed of test track 0.
PROCGEN_TEST = 1_000_000_000
#: Tracks a split holds at most.
PROCGEN_SPLIT_SIZE = 1_000_000_000
