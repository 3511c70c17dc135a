"""Golden trajectories: fixed action sequences replayed through the public API must give
the recorded observations, rewards, reward terms, ends and start draws.

What is covered (``tests/golden/``, made by ``tests/record_goldens.py``): every shipped
track (oval, paper, paper_mirror, spiral, technical) under each id family,
``Track-v1`` (fixed start), ``TrackDynamicStart-v1``, ``TrackContinuous-v1`` and
``TrackContinuousDynamicStart-v1``, two episodes each: one drives past a checkpoint,
reverses back over the last one and stands until the stall rule ends it; the second, reset
without a seed so the start draws go on in sequence, drives into a wall. Plus the scripted
driver's full lap of the oval to the goal (``Track-v1``), a time-limit truncation
(``TrackFixedStart-v1``) and two ``gymnasium.make_vec`` recordings of the batched env
(``mjdrive.vector``, its own copy of the task rules; ``num_envs=2``, dynamic start and
continuous) with checkpoints, reversing, a re-cross, a goal and autoresets after stalls and
collisions. Each step stores the observation, reward, ``terminated``/``truncated`` and every
``info`` key: the five reward terms ``r_goal``, ``r_col``, ``r_cp``, ``r_rev``, ``r_time``,
the start drawn (``start_arc_length``, and the pose ``x``, ``y``, ``yaw`` at reset), progress,
checkpoints and the end flags. So any change of the dynamics, sensors, reward, termination
or start distribution fails here, and :func:`test_goldens_contain_every_event` makes sure
the recordings keep containing each event (checkpoint, backward, re-cross, collision,
stall, goal, truncation).

Tolerance: floats (observations, rewards, reward terms, info floats) match with
``rtol=1e-5, atol=1e-6`` (``numpy.isclose``); booleans (``terminated``, ``truncated``, flags),
integers (checkpoint indices and counts), step counts and event counts match exactly.
Why: MuJoCo is deterministic on one machine, but another CPU, compiler or MuJoCo build may
change the last bits of a float (about 1e-12 relative at first; the replay is open loop,
so no controller feeds them back, and a few hundred steps of contact-free driving grow them
only slowly). 1e-5 relative is ~100 float32 ulps of an observation and a millimetre over
100 m of position or arc length: far above that noise, far below any change that matters
(a reward magnitude, a sensor, a start draw or one physics sub-step changes values by 1e-3
and more within a few steps). A tolerance on floats alone would not be enough: an episode
that ends one step earlier or later fails on the exact ``terminated``/``truncated`` arrays
and step counts.

Re-recording is deliberate (``python tests/record_goldens.py``, which prints what changed)
and goes with a CHANGELOG entry and an env version bump; see CONTRIBUTING.md.
"""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from record_goldens import (
    ATOL,
    FAMILIES,
    MANIFEST,
    REQUIRED_EVENTS,
    RTOL,
    TRACKS,
    actions_of,
    compare,
    events,
    load,
    play,
    read_manifest,
)

from mjdrive.assets import track_names
from mjdrive.gym_env import CONTINUOUS_ENV_IDS, ENV_IDS

RECORDINGS = sorted(read_manifest()["recordings"]) if MANIFEST.exists() else []


@pytest.fixture(scope="module")
def manifest():
    return read_manifest()


@pytest.mark.parametrize("name", RECORDINGS)
def test_golden_replays(name, manifest):
    entry = manifest["recordings"][name]
    golden = load(name)
    replay = play(entry["spec"], actions_of(golden))
    problems = compare(golden, replay, rtol=RTOL, atol=ATOL)
    rerecord = "re-record deliberately with `python tests/record_goldens.py` (CONTRIBUTING.md)"
    assert not problems, (
        f"{name} ({entry['spec']['env_id']}) no longer replays as recorded; if the task was "
        f"meant to change, bump the env version and {rerecord}:\n  " + "\n  ".join(problems)
    )
    steps = [len(replay[f"e{k}.reward"]) for k in range(len(entry["steps"]))]
    assert steps == entry["steps"]
    assert events(replay, manifest["rewards"]) == entry["events"]


def test_goldens_contain_every_event(manifest):
    """The coverage cannot silently vanish: each event occurs in the recorded arrays."""
    assert RECORDINGS, f"no goldens at {MANIFEST}; record them with tests/record_goldens.py"
    totals = dict.fromkeys(REQUIRED_EVENTS, 0)
    for name in RECORDINGS:
        counts = events(load(name), manifest["rewards"])
        assert counts == manifest["recordings"][name]["events"], name
        for key, value in counts.items():
            totals[key] += value
    missing = [event for event in REQUIRED_EVENTS if totals[event] == 0]
    assert not missing, f"no golden contains {missing}: {totals}"
    # The batched env (mjdrive.vector, its own copy of the task rules) on its own.
    vector = dict.fromkeys(REQUIRED_EVENTS, 0)
    for name in RECORDINGS:
        if manifest["recordings"][name]["spec"]["kind"] == "vector":
            for key, value in manifest["recordings"][name]["events"].items():
                vector[key] += value
    missing = [event for event in REQUIRED_EVENTS if event != "truncated" and not vector[event]]
    assert not missing, f"no vector golden contains {missing}: {vector}"
    # Each per-track, per-family recording holds every event its two scripts are for.
    for track in TRACKS:
        for family in FAMILIES:
            counts = manifest["recordings"][f"{track}-{family}"]["events"]
            for event in ("checkpoint", "backward", "recross", "stall", "collision"):
                assert counts[event] >= 1, (track, family, event, counts)


def test_goldens_cover_every_track_and_id(manifest):
    specs = [r["spec"] for r in manifest["recordings"].values()]
    assert set(ENV_IDS) | set(CONTINUOUS_ENV_IDS) <= {s["env_id"] for s in specs}
    assert any(s["kind"] == "vector" for s in specs)
    assert set(track_names()) == set(TRACKS)
    for env_id, _ in FAMILIES.values():
        recorded = {s["make_kwargs"]["track"] for s in specs if s["env_id"] == env_id}
        assert set(TRACKS) <= recorded, (env_id, sorted(recorded))


def test_reward_magnitudes_match_the_goldens(manifest):
    env = gymnasium.make("mjdrive/Track-v1", track="oval")
    try:
        assert dict(env.unwrapped.task.rewards) == manifest["rewards"]
    finally:
        env.close()


def test_compare_catches_small_changes():
    """The comparator itself: a 1e-4 change, a flipped end flag or a shorter episode fail."""
    golden = load(RECORDINGS[0])
    assert compare(golden, golden) == []
    for key, change in (
        ("e0.obs", lambda a: a * np.float32(1 + 1e-4)),
        ("e0.info.x", lambda a: a + 1e-4),
        ("e0.terminated", lambda a: np.roll(a, 1)),
        ("e0.reward", lambda a: a[:-1]),
    ):
        changed = dict(golden, **{key: change(golden[key])})
        assert compare(golden, changed), key
