"""Records the golden trajectories that ``tests/test_golden.py`` replays.

    python tests/record_goldens.py            # re-record every golden, print what changed
    python tests/record_goldens.py --check    # replay and compare only; writes nothing

Re-recording is deliberate: it goes with a CHANGELOG entry and an env version bump
(``Track-v1`` -> ``Track-v2``), because a golden that changes means the task changed
(see CONTRIBUTING.md). Nothing in the default test run writes here.

How a golden is made: a scripted driver (:class:`~mjdrive.controllers.PurePursuitController`
and a continuous twin, plus braking and reversing phases) chooses the actions once, closed
loop. Those actions are then replayed open loop through the public API
(``gymnasium.make(env_id, ...)``, ``reset(seed=...)``, ``step``; ``gymnasium.make_vec`` for
the batched env) by :func:`play`, the same function the test uses, and what the replay
returns is stored: the actions, every observation, reward, ``terminated``/``truncated`` and
every ``info`` key (the five reward terms ``r_goal`` ... ``r_time``, the start drawn
``start_arc_length``, pose, progress, checkpoints, flags), at reset and at every step.

Files: ``tests/golden/<name>.npz`` (the arrays, keys ``e<k>.<field>`` per episode) and
``tests/golden/manifest.json`` (per recording: env id, make kwargs, seeds, steps, events;
plus the reward magnitudes the events are decoded with). The JSON is meant to be read in a
diff.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import gymnasium
import numpy as np

if __name__ == "__main__":  # `python tests/record_goldens.py`: this checkout's mjdrive
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
import mjdrive  # noqa: E402, F401  (registers the mjdrive/... ids with Gymnasium)

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
MANIFEST = GOLDEN_DIR / "manifest.json"
FORMAT = 1

#: Tolerance of every float comparison (observations, rewards, reward terms, info floats);
#: booleans, integers and step counts compare exactly. See tests/test_golden.py.
RTOL = 1e-5
ATOL = 1e-6

#: The events the set of goldens must contain (tests/test_golden.py asserts each occurs).
REQUIRED_EVENTS = (
    "checkpoint",
    "backward",
    "recross",
    "collision",
    "stall",
    "goal",
    "truncated",
)

# Discrete actions (mjdrive.car.ACTION_TABLE order).
STRAIGHT, BRAKE, LEFT, RIGHT, TURN_LEFT, TURN_RIGHT, REVERSE = range(7)
# Continuous only: backing up at 0.3 m/s and 0.15 m/s, 0.03 and 0.015 m a step, on either
# side of the backward penalty's tolerance (mjdrive.rules.BACKWARD_TOLERANCE, 0.02 m).
CREEP, CREEP_SLOW = 7, 8
#: The id families and the continuous flag of each.
FAMILIES = {
    "fixed": ("mjdrive/Track-v1", False),
    "dynamic": ("mjdrive/TrackDynamicStart-v1", False),
    "continuous": ("mjdrive/TrackContinuous-v1", True),
    "continuous_dynamic": ("mjdrive/TrackContinuousDynamicStart-v1", True),
}
TRACKS = ("oval", "paper", "paper_mirror", "spiral", "technical")


# ---------------------------------------------------------------------------- replay
def _as_array(values: list) -> np.ndarray:
    first = values[0]
    if isinstance(first, (bool, np.bool_)):
        return np.asarray(values, dtype=bool)
    if isinstance(first, (int, np.integer)):
        return np.asarray(values, dtype=np.int64)
    return np.asarray(values, dtype=np.float64)


def make_env(spec: dict):
    """The env of a recording, through the public API."""
    if spec["kind"] == "vector":
        return gymnasium.make_vec(
            spec["env_id"],
            num_envs=spec["num_envs"],
            vectorization_mode="vector_entry_point",
            **spec["make_kwargs"],
        )
    return gymnasium.make(spec["env_id"], **spec["make_kwargs"])


def play(spec: dict, actions: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Replays ``actions`` (one array per episode) open loop; returns the recorded arrays.

    A single env: episode k is ``reset(seed=spec["seeds"][k])`` (``None``: no seed, the
    random stream goes on), then its actions until ``terminated or truncated``. A vector env
    (``spec["kind"] == "vector"``): one ``reset(seed=...)`` and the ``(T, N)`` actions, with
    the autoresets the env does on its own.
    """
    env = make_env(spec)
    try:
        if spec["kind"] == "vector":
            return _play_vector(env, spec, actions[0])
        out: dict[str, np.ndarray] = {}
        for k, (seed, episode) in enumerate(zip(spec["seeds"], actions, strict=True)):
            obs, info = env.reset(seed=seed)
            out[f"e{k}.reset_obs"] = np.asarray(obs)
            for key, value in info.items():
                out[f"e{k}.reset_info.{key}"] = _as_array([value])
            rows: dict[str, list] = {"obs": [], "reward": [], "terminated": [], "truncated": []}
            infos: dict[str, list] = {}
            for action in episode:
                a = action if spec["continuous"] else int(action)
                obs, reward, terminated, truncated, info = env.step(a)
                for name, value in zip(rows, (obs, reward, terminated, truncated), strict=True):
                    rows[name].append(value)
                for key, value in info.items():
                    infos.setdefault(key, []).append(value)
                if terminated or truncated:
                    break
            n = len(rows["reward"])
            out[f"e{k}.actions"] = np.asarray(episode[:n])
            out[f"e{k}.obs"] = np.asarray(rows["obs"], dtype=np.float32).reshape(n, -1)
            out[f"e{k}.reward"] = np.asarray(rows["reward"], dtype=np.float64)
            out[f"e{k}.terminated"] = np.asarray(rows["terminated"], dtype=bool)
            out[f"e{k}.truncated"] = np.asarray(rows["truncated"], dtype=bool)
            for key, values in infos.items():
                out[f"e{k}.info.{key}"] = _as_array(values)
        return out
    finally:
        env.close()


def _play_vector(env, spec: dict, actions: np.ndarray) -> dict[str, np.ndarray]:
    obs, info = env.reset(seed=spec["seeds"][0])
    out: dict[str, np.ndarray] = {"e0.reset_obs": np.asarray(obs)}
    keys = [k for k in info if not k.startswith("_")]
    for key in keys:
        out[f"e0.reset_info.{key}"] = np.asarray(info[key])[None]
    n = env.num_envs
    rows: dict[str, list] = {k: [] for k in ("obs", "reward", "terminated", "truncated")}
    rows.update({k: [] for k in ("final_mask", "final_obs")})
    infos: dict[str, list] = {k: [] for k in keys}
    finals: dict[str, list] = {k: [] for k in keys}
    for action in actions:
        obs, reward, terminated, truncated, info = env.step(action)
        rows["obs"].append(np.asarray(obs, dtype=np.float32))
        rows["reward"].append(np.asarray(reward, dtype=np.float64))
        rows["terminated"].append(np.asarray(terminated, dtype=bool))
        rows["truncated"].append(np.asarray(truncated, dtype=bool))
        mask = np.asarray(info.get("_final_info", np.zeros(n, dtype=bool)), dtype=bool)
        rows["final_mask"].append(mask)
        final_obs = np.zeros((n, obs.shape[-1]), dtype=np.float32)
        for i in np.flatnonzero(mask):
            final_obs[i] = info["final_obs"][i]
        rows["final_obs"].append(final_obs)
        for key in keys:
            infos[key].append(np.asarray(info[key]))
            if "final_info" in info:
                finals[key].append(np.asarray(info["final_info"][key]))
            else:
                finals[key].append(np.zeros_like(np.asarray(info[key])))
    out["e0.actions"] = np.asarray(actions)
    for name, values in rows.items():
        out[f"e0.{name}"] = np.stack(values)
    for key in keys:
        out[f"e0.info.{key}"] = np.stack(infos[key])
        out[f"e0.final_info.{key}"] = np.stack(finals[key])
    return out


def episodes(data: dict[str, np.ndarray]) -> list[int]:
    return sorted({int(k.split(".")[0][1:]) for k in data})


def actions_of(data: dict[str, np.ndarray]) -> list[np.ndarray]:
    return [data[f"e{k}.actions"] for k in episodes(data)]


def events(data: dict[str, np.ndarray], rewards: dict[str, float]) -> dict[str, int]:
    """Counts of the events in a recording (steps at which each happened, all cars).

    ``r_rev`` is the sum of two terms, the backward penalty and the re-cross penalty; they
    are told apart by its value (with the recorded magnitudes: only one combination of the
    two gives each value). ``r_col`` pays both a collision and a stall; the ``collision`` and
    ``stalled`` flags of ``info`` tell them apart.
    """
    counts = dict.fromkeys(REQUIRED_EVENTS, 0)
    bp, rp = rewards["backward_penalty"], rewards["recross_penalty"]
    for k in episodes(data):

        def get(key, k=k):
            value = data[f"e{k}.info.{key}"]
            if f"e{k}.final_mask" in data:  # a vector env: the ending step's info is "final"
                value = np.where(data[f"e{k}.final_mask"], data[f"e{k}.final_info.{key}"], value)
            return value

        r_rev = get("r_rev")
        backward = np.isclose(r_rev, bp) | np.isclose(r_rev, bp + rp)
        recross = np.isclose(r_rev, rp) | np.isclose(r_rev, bp + rp)
        counts["checkpoint"] += int((get("r_cp") > 0).sum())
        counts["backward"] += int(backward.sum())
        counts["recross"] += int(recross.sum())
        counts["collision"] += int(get("collision").sum())
        counts["stall"] += int(get("stalled").sum())
        counts["goal"] += int(get("goal").sum())
        counts["truncated"] += int(data[f"e{k}.truncated"].sum())
    return counts


def compare(
    golden: dict[str, np.ndarray], replay: dict[str, np.ndarray], rtol=RTOL, atol=ATOL
) -> list[str]:
    """What differs between two recordings, one line per field (empty: they match).

    Step counts, booleans and integers exactly; floats with ``rtol``/``atol``. Arrays of
    different length (an episode that ended at another step) are compared over the common
    steps as well, so the first divergence is named.
    """
    problems = []
    for key in sorted(set(golden) - set(replay)):
        problems.append(f"{key}: missing from the replay")
    for key in sorted(set(replay) - set(golden)):
        problems.append(f"{key}: new in the replay (not in the golden)")
    for key in sorted(set(golden) & set(replay)):
        g, r = np.asarray(golden[key]), np.asarray(replay[key])
        if g.shape != r.shape:
            if key.endswith(".reward"):
                problems.append(f"{key}: {len(g)} steps recorded, {len(r)} replayed")
            if g.ndim != r.ndim or g.shape[1:] != r.shape[1:]:
                problems.append(f"{key}: shape {g.shape} recorded, {r.shape} replayed")
                continue
            n = min(len(g), len(r))
            g, r = g[:n], r[:n]
        if g.dtype.kind in "fc" or r.dtype.kind in "fc":
            g64, r64 = g.astype(np.float64), r.astype(np.float64)
            bad = ~np.isclose(r64, g64, rtol=rtol, atol=atol, equal_nan=True)
        else:
            bad = g != r
        if bad.any():
            first = np.argwhere(bad)[0]
            at = tuple(int(i) for i in first)
            detail = f"recorded {g[at]!r}, replayed {r[at]!r}"
            if g.dtype.kind in "fc":
                diff = np.abs(g.astype(np.float64) - r.astype(np.float64))
                detail += f", max |diff| {np.nanmax(diff):.3g}"
            problems.append(f"{key}: {int(bad.sum())} values differ, first at {at}: {detail}")
    return problems


def load(name: str) -> dict[str, np.ndarray]:
    with np.load(GOLDEN_DIR / f"{name}.npz") as f:
        return {key: f[key] for key in f.files}


def read_manifest() -> dict:
    return json.loads(MANIFEST.read_text(encoding="utf-8"))


# ---------------------------------------------------------------------------- scripts
class ContinuousPursuit:
    """Pure pursuit for the continuous action ``(speed, steer)``; generation only."""

    def __init__(self, track, speed=0.3):
        self.track, self.speed, self._s = track, speed, None

    def act(self, physics) -> np.ndarray:
        x, y, yaw = physics.pose()
        v = physics.speed()
        s, _ = self.track.project(x, y, s_hint=self._s)
        self._s = s
        lookahead = float(np.clip(2.0 + 0.3 * v, 2.0, 6.0))
        tx, ty = self.track.point_at(s + lookahead)
        alpha = (math.atan2(ty - y, tx - x) - yaw + math.pi) % (2 * math.pi) - math.pi
        steer = float(np.clip(6.0 * math.sin(alpha) / lookahead, -1.0, 1.0))
        speed = self.speed * (1.0 - 0.6 * min(abs(alpha), 1.0))
        return np.array([speed, steer], dtype=np.float32)


def _continuous(action: int) -> np.ndarray:
    """A discrete script step as a continuous action (off the grid, so the map is used)."""
    table = {
        STRAIGHT: (0.9, 0.05),
        BRAKE: (0.0, 0.0),
        LEFT: (0.8, 0.7),
        REVERSE: (-0.9, -0.05),
        CREEP: (-0.1, 0.0),
        CREEP_SLOW: (-0.05, 0.0),
    }
    return np.array(table[action], dtype=np.float32)


def _drive_reverse_stall(env, seed, continuous, max_steps=400) -> np.ndarray:
    """Drives past a checkpoint, brakes, reverses back over the last one, then stands
    until the stall rule ends the episode (checkpoints, backward, re-cross, stall)."""
    from mjdrive.controllers import PurePursuitController

    _, info = env.reset(seed=seed)
    u = env.unwrapped
    pursuit = ContinuousPursuit(u.track) if continuous else PurePursuitController(u.track)
    passed0, phase, actions, hold = info["checkpoints_passed"], "drive", [], 0
    for _ in range(max_steps):
        if phase == "drive" and info["checkpoints_passed"] >= passed0 + 1:
            phase = "brake"
        if phase == "brake" and info["speed"] < 0.2:
            phase = "reverse"
        if phase == "reverse" and info["r_rev"] <= u.task.rewards["recross_penalty"]:
            phase, hold = "back_more", 3
        if phase == "back_more":
            hold -= 1
            if hold < 0:
                phase, hold = ("creep", 8) if continuous else ("stand", 0)
        if phase in ("creep", "creep_slow"):
            hold -= 1
            if hold < 0:
                phase, hold = ("creep_slow", 8) if phase == "creep" else ("stand", 0)
        if phase == "drive":
            a = pursuit.act(u.physics)
        else:
            step = {
                "reverse": REVERSE,
                "back_more": REVERSE,
                "creep": CREEP,
                "creep_slow": CREEP_SLOW,
            }.get(phase, BRAKE)
            a = _continuous(step) if continuous else step
        actions.append(a)
        _, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    return np.asarray(actions)


def _crash(env, seed, continuous, max_steps=300) -> np.ndarray:
    """Straight for 15 steps, then a 3 m circle at speed until it hits a wall."""
    env.reset(seed=seed)
    actions = []
    for i in range(max_steps):
        step = STRAIGHT if i < 15 else LEFT
        a = _continuous(step) if continuous else step
        actions.append(a)
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    return np.asarray(actions)


def _pursuit(env, seed, continuous, max_steps=1000) -> np.ndarray:
    """The scripted driver until the episode ends (the goal, on the oval)."""
    from mjdrive.controllers import PurePursuitController

    env.reset(seed=seed)
    u = env.unwrapped
    pursuit = ContinuousPursuit(u.track) if continuous else PurePursuitController(u.track)
    actions = []
    for _ in range(max_steps):
        a = pursuit.act(u.physics)
        actions.append(a)
        _, _, terminated, truncated, _ = env.step(a)
        if terminated or truncated:
            break
    return np.asarray(actions)


def _vector_actions(num_envs, steps, continuous) -> np.ndarray:
    """Car 0 drives 12 steps, brakes 10, reverses (backward, re-cross; the continuous one
    then creeps back on either side of the backward tolerance), then brakes (stalls, is
    reset, stalls again); car 1 drives 10 steps and circles at speed, over and over
    (collisions and resets); further cars alternate the two."""
    if continuous:
        first = [STRAIGHT] * 12 + [BRAKE] * 10 + [REVERSE] * 18 + [CREEP] * 10 + [CREEP_SLOW] * 10
    else:
        first = [STRAIGHT] * 12 + [BRAKE] * 10 + [REVERSE] * 30
    out = []
    for t in range(steps):
        second = STRAIGHT if t % 30 < 10 else LEFT
        row = [
            (first[t] if t < len(first) else BRAKE) if i % 2 == 0 else second
            for i in range(num_envs)
        ]
        out.append([_continuous(a) for a in row] if continuous else row)
    return np.asarray(out)


def recordings() -> dict[str, dict]:
    """Every golden: its spec (how to make and reset the env) and its action script."""
    specs: dict[str, dict] = {}
    for track in TRACKS:
        for family, (env_id, continuous) in FAMILIES.items():
            specs[f"{track}-{family}"] = {
                "kind": "single",
                "env_id": env_id,
                "continuous": continuous,
                "make_kwargs": {"track": track},
                # Episode 2 is reset without a seed: the start draws must go on in sequence.
                "seeds": [11, None],
                "scripts": [_drive_reverse_stall, _crash],
            }
    specs["oval-goal"] = {
        "kind": "single",
        "env_id": "mjdrive/Track-v1",
        "continuous": False,
        "make_kwargs": {"track": "oval"},
        "seeds": [0],
        "scripts": [_pursuit],
    }
    specs["oval-truncated"] = {
        "kind": "single",
        "env_id": "mjdrive/TrackFixedStart-v1",
        "continuous": False,
        "make_kwargs": {"track": "oval", "task_kwargs": {"time_limit": 4.0}},
        "seeds": [0],
        "scripts": [_pursuit],
    }
    for name, env_id, continuous, track, steps in (
        ("vector-oval-dynamic", "mjdrive/TrackDynamicStart-v1", False, "oval", 150),
        ("vector-technical-continuous", "mjdrive/TrackContinuous-v1", True, "technical", 100),
    ):
        specs[name] = {
            "kind": "vector",
            "env_id": env_id,
            "continuous": continuous,
            "num_envs": 2,
            "make_kwargs": {"track": track, "num_threads": 1},
            "seeds": [5],
            "actions": _vector_actions(2, steps, continuous),
        }
    return specs


def generate(spec: dict) -> list[np.ndarray]:
    """The action sequences of a recording (closed loop, once)."""
    if spec["kind"] == "vector":
        return [spec["actions"]]
    env = make_env(spec)
    try:
        return [
            script(env, seed, spec["continuous"])
            for script, seed in zip(spec["scripts"], spec["seeds"], strict=True)
        ]
    finally:
        env.close()


def public_spec(spec: dict) -> dict:
    return {k: v for k, v in spec.items() if k not in ("scripts", "actions")}


def default_rewards() -> dict[str, float]:
    env = gymnasium.make("mjdrive/Track-v1", track="oval")
    try:
        return {k: float(v) for k, v in env.unwrapped.task.rewards.items()}
    finally:
        env.close()


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true", help="compare only, write nothing")
    args = parser.parse_args(argv)
    import mujoco

    old = read_manifest() if MANIFEST.exists() else {"recordings": {}}
    rewards = default_rewards()
    if old.get("rewards") not in (None, rewards):
        print(f"reward magnitudes: {old['rewards']} -> {rewards}")
    manifest = {
        "format": FORMAT,
        "recorded_with": {"mjdrive": mjdrive.__version__, "mujoco": mujoco.__version__},
        "rtol": RTOL,
        "atol": ATOL,
        "rewards": rewards,
        "recordings": {},
    }
    changed = 0
    totals = dict.fromkeys(REQUIRED_EVENTS, 0)
    for name, spec in recordings().items():
        if args.check:
            if name not in old["recordings"]:
                print(f"{name}: not recorded")
                changed += 1
                continue
            data = play(old["recordings"][name]["spec"], actions_of(load(name)))
        else:
            data = play(public_spec(spec), generate(spec))
        ev = events(data, rewards)
        for key, value in ev.items():
            totals[key] += value
        steps = [len(data[f"e{k}.reward"]) for k in episodes(data)]
        path = GOLDEN_DIR / f"{name}.npz"
        diff = compare(load(name), data) if path.exists() else ["new recording"]
        if diff:
            changed += 1
            print(f"{name}: CHANGED")
            for line in diff[:20]:
                print(f"    {line}")
            if len(diff) > 20:
                print(f"    ... and {len(diff) - 20} more")
        else:
            print(f"{name}: unchanged")
        if not args.check:
            starts = [
                data[f"e{k}.reset_info.start_arc_length"].ravel().tolist() for k in episodes(data)
            ]
            manifest["recordings"][name] = {
                "spec": public_spec(spec),
                "steps": steps,
                "start_arc_length": starts,
                "events": ev,
            }
            GOLDEN_DIR.mkdir(exist_ok=True)
            np.savez_compressed(path, **data)
    for name in sorted(set(old["recordings"]) - set(recordings())):
        print(f"{name}: no longer recorded" + ("" if args.check else " (file removed)"))
        if not args.check:
            (GOLDEN_DIR / f"{name}.npz").unlink(missing_ok=True)
        changed += 1
    print("events over all recordings:", totals)
    missing = [e for e in REQUIRED_EVENTS if not totals[e]]
    if missing:
        print(f"MISSING required events: {missing}")
    if not args.check:
        MANIFEST.write_text(json.dumps(manifest, indent=1) + "\n", encoding="utf-8")
        size = sum(p.stat().st_size for p in GOLDEN_DIR.iterdir())
        print(
            f"wrote {len(manifest['recordings'])} recordings to {GOLDEN_DIR} ({size / 1e3:.0f} kB)"
        )
    print(f"{changed} recording(s) changed")
    return 1 if (args.check and changed) or missing else 0


if __name__ == "__main__":
    sys.exit(main())
