"""Do the tests catch a change of the benchmark's contract? One mutation at a time.

    .venv/bin/python scripts/check_contract_mutations.py [--tests tests/test_contract.py]
        [--only NAME ...] [--fail-fast] [--keep] [--list]

For each mutation below, edits one line of a copy of the checkout (a reward default of eq. 2,
the stall rule, the jitter, the start draw, the time limit, the control step; in
``mjdrive/suite/track.py`` and in its line-by-line batched copy ``mjdrive/vector/``), runs the
tests in the copy (default: pytest's default selection) and prints which tests failed. A
mutation no test fails is a hole in the tests. The copy, the check that it imports its own
``mjdrive`` and the runs are ``scripts/mutation_testing.py``'s.

The reward magnitudes, ``STALL_DISTANCE`` and ``BACKWARD_TOLERANCE`` exist once, in
``mjdrive/suite/track.py``: ``mjdrive/vector/task.py`` imports the constants and copies the
configured ``task.rewards``, ``stall_time`` and jitter, but repeats every rule that uses
them. So the constants are mutated in ``track.py`` (which both paths read) and each rule's
use of them in ``vector/task.py`` and ``vector/env.py`` (which only the batched path runs).

Exit status: 0 if every mutation was caught, 1 if some survived, 2 if the copy cannot be set
up, the unmutated copy fails its tests or a mutation no longer applies.
"""

from __future__ import annotations

import sys
from pathlib import Path

if str(Path(__file__).resolve().parent) not in sys.path:  # imported, not run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutation_testing import Replace, main  # noqa: E402

TRACK = "mjdrive/suite/track.py"
VTASK = "mjdrive/vector/task.py"
VENV = "mjdrive/vector/env.py"

MUTATIONS = [
    # --- the constants (mjdrive/suite/track.py; both paths read them)
    Replace("goal reward 100 -> 50", TRACK, "GOAL_REWARD = 100.0", "GOAL_REWARD = 50.0"),
    Replace(
        "collision -100 -> -50", TRACK, "COLLISION_PENALTY = -100.0", "COLLISION_PENALTY = -50.0"
    ),
    Replace("checkpoint 5 -> 2.5", TRACK, "CHECKPOINT_REWARD = 5.0", "CHECKPOINT_REWARD = 2.5"),
    Replace("recross -1 -> -2", TRACK, "RECROSS_PENALTY = -1.0", "RECROSS_PENALTY = -2.0"),
    Replace("backward -0.1 -> -0.2", TRACK, "BACKWARD_PENALTY = -0.1", "BACKWARD_PENALTY = -0.2"),
    Replace("time -0.01 -> -0.02", TRACK, "TIME_PENALTY = -0.01", "TIME_PENALTY = -0.02"),
    Replace(
        "stall penalty = collision -> 0",
        TRACK,
        'self.rewards["collision_penalty"] if stall_penalty is None',
        "0.0 if stall_penalty is None",
    ),
    Replace("STALL_DISTANCE 1.0 -> 0.05", TRACK, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 0.05"),
    Replace("STALL_DISTANCE 1.0 -> 1.5", TRACK, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 1.5"),
    Replace("stall time 5.0 -> 4.5", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 4.5"),
    Replace("stall time 5.0 -> 6.0", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 6.0"),
    Replace(
        "BACKWARD_TOLERANCE 0.02 -> 0.05",
        TRACK,
        "BACKWARD_TOLERANCE = 0.02",
        "BACKWARD_TOLERANCE = 0.05",
    ),
    Replace("lateral jitter 0.5 -> 0.25", TRACK, "LATERAL_JITTER = 0.5", "LATERAL_JITTER = 0.25"),
    Replace("lateral jitter 0.5 -> 1.0", TRACK, "LATERAL_JITTER = 0.5", "LATERAL_JITTER = 1.0"),
    Replace("yaw jitter 0.15 -> 0.075", TRACK, "YAW_JITTER = 0.15", "YAW_JITTER = 0.075"),
    Replace("yaw jitter 0.15 -> 0.3", TRACK, "YAW_JITTER = 0.15", "YAW_JITTER = 0.3"),
    Replace(
        "fixed start jittered by default",
        TRACK,
        "lateral_jitter = _DEFAULT_LATERAL_JITTER if dynamic_start else 0.0",
        "lateral_jitter = _DEFAULT_LATERAL_JITTER",
    ),
    Replace(
        "dynamic start on half the loop",
        TRACK,
        "s = self.random.uniform(0.0, self.track.length)",
        "s = self.random.uniform(0.0, self.track.length / 2)",
    ),
    Replace(
        "time limit floor 60 s -> 30 s",
        TRACK,
        "max(60.0, track_obj.goal_s / 4.0)",
        "max(30.0, track_obj.goal_s / 4.0)",
    ),
    Replace(
        "time limit 4 m/s -> 5 m/s",
        TRACK,
        "max(60.0, track_obj.goal_s / 4.0)",
        "max(60.0, track_obj.goal_s / 5.0)",
    ),
    Replace(
        "control timestep 0.1 -> 0.2",
        TRACK,
        "_CONTROL_TIMESTEP = 0.1\n",
        "_CONTROL_TIMESTEP = 0.2\n",
    ),
    # --- the batched copy of the rules (mjdrive/vector/; only make_vec runs them)
    Replace(
        "vector: rewards config copy",
        VTASK,
        "self.rewards = dict(task.rewards)",
        "self.rewards = dict(task.rewards, checkpoint_reward=2.5)",
    ),
    Replace(
        "vector: time term x2",
        VTASK,
        'terms[4] = r["time_penalty"]',
        'terms[4] = 2 * r["time_penalty"]',
    ),
    Replace(
        "vector: goal term x0.5",
        VTASK,
        'np.where(goal_now, r["goal_reward"], 0.0)',
        'np.where(goal_now, 0.5 * r["goal_reward"], 0.0)',
    ),
    Replace(
        "vector: collision term x0.5",
        VTASK,
        'np.where(hit, r["collision_penalty"], 0.0)',
        'np.where(hit, 0.5 * r["collision_penalty"], 0.0)',
    ),
    Replace(
        "vector: stall term x0.5",
        VTASK,
        'np.where(stall, r["stall_penalty"], terms[1])',
        'np.where(stall, 0.5 * r["stall_penalty"], terms[1])',
    ),
    Replace(
        "vector: checkpoint term x0.5",
        VTASK,
        'terms[2] + r["checkpoint_reward"]',
        'terms[2] + 0.5 * r["checkpoint_reward"]',
    ),
    Replace(
        "vector: recross term x2",
        VTASK,
        'terms[3] + r["recross_penalty"]',
        'terms[3] + 2 * r["recross_penalty"]',
    ),
    Replace(
        "vector: backward term x2",
        VTASK,
        '0.0 + r["backward_penalty"]',
        '0.0 + 2 * r["backward_penalty"]',
    ),
    Replace(
        "vector: backward tolerance 0.05",
        VTASK,
        "ds < -BACKWARD_TOLERANCE",
        "ds < -0.05",
    ),
    Replace(
        "vector: stall distance 0.05",
        VTASK,
        "mark_old + STALL_DISTANCE",
        "mark_old + 0.05",
    ),
    Replace(
        "vector: stall time - 0.5 s",
        VTASK,
        "elapsed - last_time > self.stall_time",
        "elapsed - last_time > self.stall_time - 0.5",
    ),
    Replace(
        "vector: jitter halved",
        VTASK,
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter, task.yaw_jitter",
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter / 2, task.yaw_jitter / 2",
    ),
    Replace(
        "vector: dynamic start on half the loop",
        VTASK,
        "s = random.uniform(0.0, track.length)",
        "s = random.uniform(0.0, track.length / 2)",
    ),
    Replace(
        "vector: truncation one step late",
        VENV,
        "truncated = self._steps >= self._step_limit",
        "truncated = self._steps > self._step_limit",
    ),
]


if __name__ == "__main__":
    sys.exit(main(MUTATIONS, [], __doc__))
