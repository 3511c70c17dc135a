"""Do the tests catch a change of the benchmark's contract? One mutation at a time.

    .venv/bin/python scripts/check_contract_mutations.py [--tests tests/test_contract.py]
        [--only NAME ...] [--fail-fast] [--keep] [--list]

For each mutation below, edits one line of a copy of the checkout (a reward default of eq. 2,
the stall rule, the jitter, the start draw, the time limit, the control step; in
``mjdrive/suite/track.py``, ``mjdrive/rules.py`` and ``mjdrive/vector/env.py``), runs the
tests in the copy (default: pytest's default selection) and prints which tests failed. A
mutation no test fails is a hole in the tests. The copy, the check that it imports its own
``mjdrive`` and the runs are ``scripts/mutation_testing.py``'s.

The reward magnitudes and the jitter defaults are options of ``TrackTask``
(``mjdrive/suite/track.py``); ``STALL_DISTANCE``, ``BACKWARD_TOLERANCE`` and every rule that
uses them are in ``mjdrive/rules.py``, which the single env (N = 1) and the vector env (N
cars) both run; the vector env's own step count is in ``mjdrive/vector/env.py``.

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
RULES = "mjdrive/rules.py"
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
        'rewards["collision_penalty"] if stall_penalty is None',
        "0.0 if stall_penalty is None",
    ),
    Replace("STALL_DISTANCE 1.0 -> 0.05", RULES, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 0.05"),
    Replace("STALL_DISTANCE 1.0 -> 1.5", RULES, "STALL_DISTANCE = 1.0", "STALL_DISTANCE = 1.5"),
    Replace("stall time 5.0 -> 4.5", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 4.5"),
    Replace("stall time 5.0 -> 6.0", TRACK, "_STALL_TIME = 5.0", "_STALL_TIME = 6.0"),
    Replace(
        "BACKWARD_TOLERANCE 0.02 -> 0.05",
        RULES,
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
    # --- the rules (mjdrive/rules.py; both paths run them) and the vector env's step count
    Replace(
        "rules: rewards config copy",
        RULES,
        "self.rewards = dict(task.rewards)",
        "self.rewards = dict(task.rewards, checkpoint_reward=2.5)",
    ),
    Replace(
        "rules: time term x2",
        RULES,
        'terms[4, rows] = r_rev, r["time_penalty"]',
        'terms[4, rows] = r_rev, 2 * r["time_penalty"]',
    ),
    Replace(
        "rules: goal term x0.5",
        RULES,
        '_where(goal_now, r["goal_reward"], 0.0)',
        '_where(goal_now, 0.5 * r["goal_reward"], 0.0)',
    ),
    Replace(
        "rules: collision term x0.5",
        RULES,
        '_where(hit, r["collision_penalty"], 0.0)',
        '_where(hit, 0.5 * r["collision_penalty"], 0.0)',
    ),
    Replace(
        "rules: stall term x0.5",
        RULES,
        '_where(stall, r["stall_penalty"], r_col)',
        '_where(stall, 0.5 * r["stall_penalty"], r_col)',
    ),
    Replace(
        "rules: checkpoint term x0.5",
        RULES,
        'r_cp + r["checkpoint_reward"]',
        'r_cp + 0.5 * r["checkpoint_reward"]',
    ),
    Replace(
        "rules: recross term x2",
        RULES,
        'r_rev + r["recross_penalty"]',
        'r_rev + 2 * r["recross_penalty"]',
    ),
    Replace(
        "rules: backward term x2",
        RULES,
        '0.0 + r["backward_penalty"]',
        '0.0 + 2 * r["backward_penalty"]',
    ),
    Replace(
        "rules: backward tolerance 0.05",
        RULES,
        "ds < -BACKWARD_TOLERANCE",
        "ds < -0.05",
    ),
    Replace(
        "rules: stall distance 0.05",
        RULES,
        "mark_old + STALL_DISTANCE",
        "mark_old + 0.05",
    ),
    Replace(
        "rules: stall time - 0.5 s",
        RULES,
        "elapsed - last_time > self.stall_time",
        "elapsed - last_time > self.stall_time - 0.5",
    ),
    Replace(
        "rules: jitter halved",
        RULES,
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter, task.yaw_jitter",
        "self.lateral_jitter, self.yaw_jitter = task.lateral_jitter / 2, task.yaw_jitter / 2",
    ),
    Replace(
        "rules: dynamic start on half the loop",
        RULES,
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
