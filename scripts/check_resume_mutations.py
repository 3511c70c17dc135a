"""Does a test catch a resume that forgets a random state? One deleted restore at a time.

    .venv/bin/python scripts/check_resume_mutations.py [--tests tests/test_resume_real.py]
        [--only NAME ...] [--fail-fast] [--keep] [--list]

For each restore of a resume (``build_run`` in ``train/runs/build.py``; and, as finer rows, what
those call: the three global generators of ``train.checkpoint.set_rng_state``, the replay's
generator, the envs' ``set_rng_state``; and the update budget's pending fraction of
``train/actor_learner/loop_sync.py``) replaces that one statement of a copy of the checkout
with ``pass``
(or, where a statement is an ``if`` or an argument, disables it), runs the tests in the copy
and prints which tests failed. A restore whose deletion no test notices is a hole in the
tests (or a dead restore). The copy, the check that it imports its own code and the runs are
``scripts/mutation_testing.py``'s.

Each restore is found by its source text; one that does not occur exactly once (the code
moved on) stops the script with exit status 2 before any test runs.

Exit status: 0 if every deletion was caught, 1 if some survived, 2 if the copy cannot be set
up, the unmutated copy fails its tests or a restore's line is not found.
"""

from __future__ import annotations

import sys
from pathlib import Path

if str(Path(__file__).resolve().parent) not in sys.path:  # imported, not run as a script
    sys.path.insert(0, str(Path(__file__).resolve().parent))
from mutation_testing import DeleteLine, Replace, main  # noqa: E402

RUN = "train/runs/build.py"
CKPT = "train/runs/checkpoint.py"
DEFAULT_TESTS = ["tests/test_resume_real.py"]

RESTORES = [
    # --- build_run's restores (train/runs/build.py)
    DeleteLine("python/numpy/torch global RNGs", RUN, 'set_rng_state(ckpt["rng"])'),
    DeleteLine(
        "exploration RNG (explore_rng)",
        RUN,
        'explore_rng.bit_generator.state = ckpt["explore_rng"]',
    ),
    DeleteLine("replay + its RNG (--save-buffer)", RUN, 'buffer.load_state_dict(ckpt["buffer"])'),
    DeleteLine(
        "replay RNG (buffer_rng, --no-save-buffer)",
        RUN,
        'buffer.rng.bit_generator.state = ckpt["buffer_rng"]',
    ),
    DeleteLine(
        "env start draws (set_env_rng_states)",
        RUN,
        "set_env_rng_states(envs, env_rng[: cfg.num_envs])  # (0.2.0 added the eval env's)",
    ),
    DeleteLine(
        "start priority window (--start-priority)",
        RUN,
        'priority.load_state_dict(ckpt.get("start_priority"))',
    ),
    # --- the three generators set_rng_state restores (train/runs/checkpoint.py)
    DeleteLine(
        "  python random (in set_rng_state)", CKPT, 'random.setstate(_tuplify(state["python"]))'
    ),
    DeleteLine("  numpy global (in set_rng_state)", CKPT, 'np.random.set_state(state["numpy"])'),
    DeleteLine("  torch CPU (in set_rng_state)", CKPT, 'torch.set_rng_state(state["torch"])'),
    # --- what the restores above call: the replay's generator, each env's start draws
    DeleteLine(
        "  replay RNG (in ReplayBuffer.load_state_dict)",
        "train/agent/replay_buffer.py",
        'self.rng.bit_generator.state = state["rng"]',
    ),
    DeleteLine(
        "  car draws (in TrackVectorEnv.set_rng_state)",
        "mjdrive/vector/env.py",
        'self.task.random[i].set_state(state["random"])',
    ),
    DeleteLine(
        "  start draws (in TrackEnv.set_rng_state)",
        "mjdrive/gym_env.py",
        'task.random.set_state(state["random"])',
    ),
    # --- the episode counters and the held start (the pose the next reset uses, restored
    # since 0.2.0): both envs hand them to mjdrive.rules.Rules.set_start_state
    Replace(
        "  episode counter (TrackEnv)",
        "mjdrive/gym_env.py",
        'set_start_state(0, episodes, state.get("start"))',
        'set_start_state(0, None, state.get("start"))',
    ),
    Replace(
        "  held start (TrackEnv)",
        "mjdrive/gym_env.py",
        'set_start_state(0, episodes, state.get("start"))',
        "set_start_state(0, episodes, None)",
    ),
    Replace(
        "  car episode counters (TrackVectorEnv)",
        "mjdrive/vector/env.py",
        'set_start_state(i, episodes[i], state.get("start"))',
        'set_start_state(i, None, state.get("start"))',
    ),
    Replace(
        "  held start (TrackVectorEnv)",
        "mjdrive/vector/env.py",
        'set_start_state(i, episodes[i], state.get("start"))',
        "set_start_state(i, episodes[i], None)",
    ),
    DeleteLine(
        "  episode counter (in Rules.set_start_state)",
        "mjdrive/rules.py",
        "self.episodes[i] = episodes",
    ),
    Replace(
        "  held start (in Rules.set_start_state)",
        "mjdrive/rules.py",
        "if start is not None:",
        "if False:",
    ),
    DeleteLine(
        "  its hand-over (StartPriority)",
        "train/runs/start_priority.py",
        "self._hand_over()  # the envs start before the same failures again",
    ),
    # --- the update budget's fraction of an update carried over (train/actor_learner/loop_sync.py)
    Replace(
        "update budget pending (in train_sync)",
        "train/actor_learner/loop_sync.py",
        'pending=c["update_pending"]',
        "pending=0",
    ),
]


if __name__ == "__main__":
    sys.exit(main(RESTORES, DEFAULT_TESTS, __doc__))
