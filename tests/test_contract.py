"""The benchmark's contract by value: numbers written here, not read back from the config.

Every other test compares against ``env.task.rewards[...]`` and the like, which echo the
config, so changing a default (a reward of eq. 2, the stall rule, the jitter, the time limit)
leaves them green. These tests drive one car into each situation through the public API,
``gymnasium.make("mjdrive/Track-v1", ...)`` and the batched
``gymnasium.make_vec("mjdrive/Track-v1", num_envs=1)`` (``mjdrive.vector``, whose task is a
line-by-line copy of the single one: both copies are pinned), and assert the literal values
of docs/TASK.md. ``scripts/check_contract_mutations.py`` checks that they catch a change of
each constant.

The numbers and where they come from (``mjdrive/suite/track.py``):

* eq. 2: goal +100, collision -100 (a stall pays it too), checkpoint +5 per checkpoint
  passed for the first time, re-crossing the last passed checkpoint backwards -1, moving
  backwards -0.1 **per step** (any step losing more than 2 cm of arc length, however far),
  time -0.01 per step.
* Stall: the clock restarts whenever the furthest progress reaches 1 m (``STALL_DISTANCE``)
  past the last mark; the episode ends at the first step whose sim time since that restart
  exceeds 5.0 s (``stall_time``). The sim time of step k accumulates 5 physics steps of
  0.02 s each and falls a few ulps short of k * 0.1 s, so 5.0 s is exceeded at step 51, not
  50.
* Time limit: ``max(60 s, goal_s / 4 m/s)``; dm_control truncates at the first step count
  >= time_limit / 0.1 s, i.e. at step ceil(time_limit / 0.1).
* Starts: the fixed start is not jittered by default; the dynamic start draws the arc length
  uniformly over the whole loop and jitters it by U(-0.5, 0.5) m across the track and
  U(-0.15, 0.15) rad in heading.
* State: 8 ranges / d_max (20 m; a miss reads 1), v / v_max (20 m/s), psi_err; control step
  0.1 s (5 x 0.02 s), 7 actions in eq. 3 order, the continuous ids' ``Box(-1, 1, (2,))``.
"""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest

import mjdrive  # noqa: F401  (registers the ids)
from mjdrive import rules
from mjdrive.car import ACTION_NAMES, ACTION_TABLE
from mjdrive.centerline import Track, load_track

PATHS = ("single", "vector")
#: The shipped oval: a 40 m straight from the fixed start (0, 0) heading east, 4 m wide.
OVAL = "oval"
#: The oval's first checkpoint ahead of the start: 17 checkpoints around 173.978858 m.
OVAL_CP1 = 173.978858 / 17
#: The oval's centerline re-started mid-straight at (20, 0) with the goal 18 m ahead at
#: (38, 0): no wall within d_max = 20 m ahead or behind, 2 m to either side.
MID = Track.from_points(
    load_track(OVAL).centerline,
    4.0,
    name="oval_mid",
    start_xy=(20.0, 0.0),
    goal_xy=(38.0, 0.0),
    checkpoint_spacing=10.0,
)
BRAKE, STRAIGHT, STRAIGHT_LEFT, REVERSE = 1, 0, 2, 6


class Car:
    """One car of either env path, through its public API, with scalar results.

    ``"single"``: ``gymnasium.make``; ``"vector"``: ``gymnasium.make_vec(num_envs=1)``
    (``TrackVectorEnv``). On the vector path an ending step's own observation and info are
    returned (from ``final_obs`` / ``final_info``; the env autoresets in the same step).
    """

    def __init__(self, path: str, env_id: str = "mjdrive/Track-v1", **kwargs):
        self.path = path
        if path == "single":
            self.env = gymnasium.make(env_id, **kwargs)
        else:
            self.env = gymnasium.make_vec(
                env_id, num_envs=1, vectorization_mode="vector_entry_point", num_threads=1, **kwargs
            )
        self.steps = 0

    @property
    def task(self):
        """The single env's ``TrackTask`` or the vector env's ``mjdrive.rules.Rules``."""
        return self.env.unwrapped.task

    def reset(self, seed: int = 0):
        self.steps = 0
        obs, info = self.env.reset(seed=seed)
        if self.path == "vector":
            obs, info = obs[0], _row(info)
        return obs, info

    def step(self, action):
        self.steps += 1
        if self.path == "single":
            return self.env.step(action)
        a = np.asarray([action]) if np.ndim(action) == 0 else np.asarray(action)[None]
        obs, reward, terminated, truncated, info = self.env.step(a)
        if terminated[0] or truncated[0]:
            obs, info = info["final_obs"][0], info["final_info"]
        else:
            obs = obs[0]
        return obs, float(reward[0]), bool(terminated[0]), bool(truncated[0]), _row(info)

    def close(self):
        self.env.close()


def _row(info: dict) -> dict:
    return {k: v[0].item() for k, v in info.items() if not k.startswith("_")}


@pytest.fixture(params=PATHS)
def path(request):
    return request.param


@pytest.fixture
def car(path):
    """The discrete oval, default config."""
    c = Car(path, track=OVAL)
    yield c
    c.close()


def _assert_terms(info: dict, **expected) -> None:
    """Every reward term of the step as given (r_time -0.01 unless given, others 0)."""
    want = {"r_goal": 0.0, "r_col": 0.0, "r_cp": 0.0, "r_rev": 0.0, "r_time": -0.01}
    want.update(expected)
    got = {k: info[k] for k in want}
    assert got == pytest.approx(want, abs=1e-12), f"step terms {got} != {want}"


# ------------------------------------------------------------------ defaults by value
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("task", ["fixed_start", "dynamic_start"])
def test_default_config_is_the_papers(path, task):
    c = Car(path, task=task, track=OVAL)
    t = c.task
    assert t.rewards == {
        "goal_reward": 100.0,
        "collision_penalty": -100.0,
        "checkpoint_reward": 5.0,
        "recross_penalty": -1.0,
        "backward_penalty": -0.1,
        "time_penalty": -0.01,
        "stall_penalty": -100.0,
    }
    assert t.stall_time == 5.0
    assert rules.STALL_DISTANCE == 1.0
    assert rules.BACKWARD_TOLERANCE == 0.02
    assert (t.d_max, t.v_max) == (20.0, 20.0)
    assert t.start_period == 1 and t.fixed_start_fraction == 0.0
    if task == "fixed_start":
        assert (t.lateral_jitter, t.yaw_jitter) == (0.0, 0.0)
    else:
        assert (t.lateral_jitter, t.yaw_jitter) == (0.5, 0.15)
    c.close()


# ------------------------------------------------------------------ eq. 2 by driving
def test_braking_pays_only_the_time_penalty_every_step(car):
    _, info = car.reset()
    for k in range(1, 11):
        _, reward, terminated, truncated, info = car.step(BRAKE)
        assert reward == pytest.approx(-0.01, abs=1e-12)
        _assert_terms(info)
        assert info["sim_time"] == pytest.approx(0.1 * k, abs=1e-9)  # 0.1 s per step
        assert not (terminated or truncated)


def test_checkpoint_recross_and_backward_rewards(car):
    """+5 for the first crossing of the first checkpoint, -0.1 per backward step whatever
    its length, -1 more for re-crossing the checkpoint backwards, nothing for the second
    forward crossing."""
    assert car.env.unwrapped.track.checkpoint_s[1] == pytest.approx(OVAL_CP1, abs=1e-5)
    _, info = car.reset()
    crossed = []
    # Speed up to 7 m, brake to a stop past the checkpoint (10.23 m).
    action = STRAIGHT
    while car.steps < 60:
        before = info["progress"]
        if action == STRAIGHT and before >= 7.0:
            action = BRAKE
        _, reward, terminated, _, info = car.step(action)
        assert not terminated
        if before < OVAL_CP1 <= info["progress"]:
            crossed.append(car.steps)
            assert reward == pytest.approx(5.0 - 0.01, abs=1e-12)
            _assert_terms(info, r_cp=5.0)
            assert info["checkpoints_passed"] == 1
        else:
            # Braking settles the car back by ~1 cm a step: under the 2 cm tolerance, free.
            assert info["progress"] - before > -0.02
            assert reward == pytest.approx(-0.01, abs=1e-12)
            _assert_terms(info)
        if action == BRAKE and info["speed"] < 0.01:
            break
    assert len(crossed) == 1 and info["progress"] > OVAL_CP1 + 1.0, info
    # Back up across it: every step that loses > 2 cm pays -0.1, short or long.
    backs, recrossed = [], []
    while info["progress"] > OVAL_CP1 - 1.5:
        before = info["progress"]
        _, reward, terminated, _, info = car.step(REVERSE)
        assert not terminated and car.steps < 120
        ds = info["progress"] - before
        assert ds < -0.02  # from the first reverse step on
        backs.append(-ds)
        if before >= OVAL_CP1 > info["progress"]:
            recrossed.append(car.steps)
            assert reward == pytest.approx(-1.0 - 0.1 - 0.01, abs=1e-12)
            _assert_terms(info, r_rev=-1.0 - 0.1)
        else:
            assert reward == pytest.approx(-0.1 - 0.01, abs=1e-12)
            _assert_terms(info, r_rev=-0.1)
    assert len(recrossed) == 1
    assert min(backs) < 0.05 and max(backs) > 0.25  # per step, not per metre
    # Forward again across it: no second +5.
    while info["progress"] < OVAL_CP1 + 1.0:
        before = info["progress"]
        _, reward, terminated, _, info = car.step(STRAIGHT)
        assert not terminated and car.steps < 200
        assert info["r_cp"] == 0.0
        if before < OVAL_CP1 <= info["progress"]:
            assert reward == pytest.approx(-0.01, abs=1e-12)


def test_collision_ends_the_episode_with_minus_100(car):
    car.reset()
    for _ in range(30):  # a 3 m radius left turn meets the left wall within 2.5 m
        _, reward, terminated, truncated, info = car.step(STRAIGHT_LEFT)
        if terminated:
            break
        assert reward == pytest.approx(-0.01, abs=1e-12)
    assert terminated and not truncated and info["collision"] and not info["stalled"]
    assert reward == pytest.approx(-100.0 - 0.01, abs=1e-12)
    _assert_terms(info, r_col=-100.0)


def test_goal_ends_the_episode_with_plus_100(path):
    car = Car(path, track=MID)
    car.reset()
    paid = []
    for _ in range(60):
        _, reward, terminated, truncated, info = car.step(STRAIGHT)
        paid.append(info["r_cp"])
        if terminated:
            break
    assert terminated and not truncated and info["goal"] and not info["collision"]
    assert reward == pytest.approx(100.0 - 0.01, abs=1e-12)
    _assert_terms(info, r_goal=100.0)
    assert info["progress"] >= 18.0
    assert sum(paid) == 5.0  # the checkpoint 10.23 m ahead, on the way
    car.close()


# ------------------------------------------------------------------ the stall rule: when
def _run_until_end(car, action, steps):
    for _ in range(steps):
        _, reward, terminated, truncated, info = car.step(action)
        if terminated or truncated:
            return car.steps, reward, terminated, info
    return None, reward, terminated, info


def test_held_still_the_car_stalls_at_step_51(car):
    """5.0 s without 1 m of progress: sim time 5.1 s (step 51) is the first past 5.0 s."""
    car.reset()
    end, reward, terminated, info = _run_until_end(car, BRAKE, 60)
    assert end == 51 and terminated
    assert info["stalled"] and not info["collision"]
    assert info["sim_time"] == pytest.approx(5.1, abs=1e-9)
    assert info["distance"] < 0.01
    assert reward == pytest.approx(-100.0 - 0.01, abs=1e-12)  # the stall pays r_col
    _assert_terms(info, r_col=-100.0)


def _creeper(path):
    """The continuous id: a[0] = v / 20 asks for a steady v m/s."""
    return Car(path, "mjdrive/TrackContinuous-v1", track=OVAL)


def test_creeping_under_one_metre_per_window_stalls_at_step_51(path):
    """0.16 m/s covers 0.78 m in 5.1 s: less than 1 m, so it stalls exactly as standing
    still does (a stall distance of 0.05 m would let it drive on)."""
    car = _creeper(path)
    car.reset()
    end, _, _, info = _run_until_end(car, np.array([0.16 / 20, 0.0], np.float32), 60)
    assert end == 51 and info["stalled"]
    assert 0.6 < info["distance"] < 1.0
    car.close()


def test_creeping_just_over_one_metre_per_window_never_stalls(path):
    """0.24 m/s covers 1.19 m per 5 s: each metre restarts the clock in time, for 15 s (a
    stall distance of 1.5 m would end it at step 51)."""
    car = _creeper(path)
    car.reset()
    end, _, _, info = _run_until_end(car, np.array([0.24 / 20, 0.0], np.float32), 150)
    assert end is None and not info["stalled"]
    assert 3.0 < info["distance"] < 4.0
    car.close()


def test_the_stall_clock_restarts_at_the_first_metre(path):
    """Creep until the furthest progress reaches 1 m (step m), then stand still: the stall
    comes 5.0 s after step m, at step m + 51 (as from the start: the restart takes the sim
    time of step m)."""
    car = _creeper(path)
    car.reset()
    creep, stop = np.array([0.24 / 20, 0.0], np.float32), np.zeros(2, np.float32)
    info = {"distance": 0.0}
    while info["distance"] < 1.0:
        _, _, terminated, _, info = car.step(creep)
        assert not terminated and car.steps < 60
    mark = car.steps
    assert 40 <= mark <= 46  # 1 m at 0.24 m/s
    end, _, _, info = _run_until_end(car, stop, 60)
    assert info["stalled"] and info["distance"] < 2.0
    assert end == mark + 51, (mark, end)
    car.close()


# ------------------------------------------------------------------ the time limit
#: ``max(60 s, goal_s / 4 m/s)`` per shipped track, and its step count ceil(limit / 0.1 s).
TIME_LIMITS = {
    "paper": (1710.87514175, 17109),  # 6843.500567 m start to goal
    "paper_mirror": (1710.87514175, 17109),
    "spiral": (1507.3257765, 15074),  # 6029.303106 m
    "technical": (292.904557, 2930),  # 1171.618228 m
    "oval": (60.0, 600),  # 173.978858 m / 4 m/s = 43.5 s < 60 s
}


@pytest.mark.parametrize("track", sorted(TIME_LIMITS))
def test_time_limit_by_track(track):
    limit, steps = TIME_LIMITS[track]
    env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": track})
    assert env.task.time_limit == pytest.approx(limit, rel=1e-12)
    assert math.ceil(env.task.time_limit / env.control_timestep() - 1e-9) == steps


def test_truncation_at_step_600_on_the_oval(path):
    """The whole default episode on the oval (stall off, so the car may stand)."""
    car = Car(path, track=OVAL, task_kwargs={"stall_time": 0.0})
    car.reset()
    end, _, terminated, info = _run_until_end(car, BRAKE, 610)
    assert end == 600 and not terminated
    assert info["sim_time"] == pytest.approx(60.0, abs=1e-9)
    car.close()


@pytest.mark.parametrize("track", ["paper", "technical"])
def test_truncation_step_on_long_tracks(path, track):
    """Skips ahead to 3 steps before the limit (the step counters are dm_control's
    ``Environment._step_count`` and ``TrackVectorEnv._steps``), then steps to it."""
    _, steps = TIME_LIMITS[track]
    car = Car(path, track=track, task_kwargs={"stall_time": 0.0})
    car.reset()
    if path == "single":
        car.env.unwrapped.dm_env._step_count = steps - 4
    else:
        car.env.unwrapped._steps[:] = steps - 4
    for _ in range(3):
        _, _, terminated, truncated, _ = car.step(BRAKE)
        assert not (terminated or truncated)
    _, _, terminated, truncated, _ = car.step(BRAKE)
    assert truncated and not terminated
    car.close()


# ------------------------------------------------------------------ starts
#: The fixed start pose ``(x, y, yaw)`` of each shipped track (docs/TASK.md, TRACKS.md).
FIXED_STARTS = {
    "paper": (270.0, 196.0, 0.0),
    "paper_mirror": (30.0, 196.0, math.pi),
    "oval": (0.0, 0.0, 0.0),
}


@pytest.mark.parametrize("track", sorted(FIXED_STARTS))
def test_the_fixed_start_is_one_pose_without_jitter(path, track):
    car = Car(path, track=track)
    for seed in range(5):
        _, info = car.reset(seed=seed)
        pose = (info["x"], info["y"], info["yaw"])
        assert pose == pytest.approx(FIXED_STARTS[track], abs=1e-9), (seed, pose)
        assert info["start_arc_length"] == 0.0
    car.close()


def test_dynamic_starts_cover_the_track_with_the_papers_jitter(path):
    """200 seeded draws on the paper track: the arc length uniform over the whole 7008.5 m
    loop, the lateral offset within +/-0.5 m and the heading within +/-0.15 rad, both
    reaching close to their bounds on either side."""
    track = load_track("paper")
    assert track.length == pytest.approx(7008.5, abs=0.1)
    n = 200
    if path == "single":
        env = gymnasium.make("mjdrive/TrackDynamicStart-v1", track="paper")
        infos = [env.reset(seed=seed)[1] for seed in range(n)]
        rows = {k: np.array([i[k] for i in infos]) for k in ("start_arc_length", "x", "y", "yaw")}
    else:
        env = gymnasium.make_vec(
            "mjdrive/TrackDynamicStart-v1",
            num_envs=8,
            vectorization_mode="vector_entry_point",
            track="paper",
            num_threads=1,
        )
        batches = [env.reset(seed=8 * k)[1] for k in range(n // 8)]  # car i: seed 8k + i
        rows = {k: np.concatenate([b[k] for b in batches]) for k in ("start_arc_length", "x", "y")}
        rows["yaw"] = np.concatenate([b["yaw"] for b in batches])
    env.close()
    s = rows["start_arc_length"]
    heading = track.heading_at(s)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    offset = np.stack([rows["x"], rows["y"]], axis=1) - track.point_at(s)
    lateral = np.sum(offset * normal, axis=1)
    along = np.sum(offset * np.stack([np.cos(heading), np.sin(heading)], axis=1), axis=1)
    yaw = (rows["yaw"] - heading + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(along).max() < 1e-6  # the offset is across the track only
    assert np.abs(lateral).max() <= 0.5 + 1e-9
    assert lateral.min() < -0.45 and lateral.max() > 0.45
    assert np.abs(yaw).max() <= 0.15 + 1e-9
    assert yaw.min() < -0.135 and yaw.max() > 0.135
    # Uniform over [0, length): every tenth of the loop drawn, close to the ends.
    assert s.min() >= 0.0 and s.max() < track.length
    counts = np.histogram(s, bins=10, range=(0.0, track.length))[0]
    assert counts.min() >= 8, counts
    assert s.min() < 0.02 * track.length and s.max() > 0.98 * track.length
    ks = np.max(np.abs(np.sort(s) / track.length - np.arange(1, n + 1) / n))
    assert ks < 0.1  # Kolmogorov-Smirnov distance to U(0, length)


# ------------------------------------------------------------------ spaces, state, timing
def test_spaces_and_timing(path):
    car = Car(path, track=OVAL)
    env = car.env
    single = env if path == "single" else None
    obs_space = env.observation_space if single else env.single_observation_space
    act_space = env.action_space if single else env.single_action_space
    assert isinstance(obs_space, gymnasium.spaces.Box)
    assert obs_space.shape == (10,) and obs_space.dtype == np.float32
    pi = np.float32(math.pi)
    assert obs_space.low.tolist() == [0.0] * 9 + [-pi]
    assert obs_space.high.tolist() == [1.0] * 9 + [pi]
    assert act_space == gymnasium.spaces.Discrete(7)
    assert env.unwrapped.control_timestep == 0.1
    assert env.metadata["render_fps"] == 10
    if single:
        assert env.unwrapped.physics.timestep() == 0.02  # 5 physics steps per control step
    car.close()
    cont = Car(path, "mjdrive/TrackContinuous-v1", track=OVAL)
    space = cont.env.action_space if single else cont.env.single_action_space
    assert space == gymnasium.spaces.Box(-1.0, 1.0, (2,), np.float32)
    cont.close()


def test_the_seven_actions_in_eq_3_order():
    assert ACTION_NAMES == (
        "straight",
        "brake",
        "straight_left",
        "straight_right",
        "turn_left",
        "turn_right",
        "reverse",
    )
    assert ACTION_TABLE.tolist() == [
        [20.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [20.0, 1 / 3, 0.0],
        [20.0, -1 / 3, 0.0],
        [0.0, 0.0, 1.5],
        [0.0, 0.0, -1.5],
        [-3.0, 0.0, 0.0],
    ]


def test_the_state_at_a_known_pose(path):
    """Mid-straight, on the centerline, heading along it: the side walls 2 m away (0.1 of
    d_max = 20 m), the diagonal ones 2 sqrt 2 m, nothing within 20 m ahead or behind (a
    miss reads 1); at rest; the next checkpoint straight ahead (psi_err 0)."""
    car = Car(path, track=MID)
    obs, info = car.reset()
    assert (info["x"], info["y"], info["yaw"]) == (20.0, 0.0, 0.0)
    assert obs.dtype == np.float32 and obs.shape == (10,)
    d = 2 * math.sqrt(2) / 20
    want = [1.0, d, 0.1, d, 1.0, d, 0.1, d, 0.0, 0.0]
    np.testing.assert_allclose(obs, want, atol=2e-6)
    # v / v_max over the last control step: about 5 m/s (0.25) after 1.5 s, not clipped.
    for _ in range(15):
        obs, _, _, _, info = car.step(STRAIGHT)
    assert obs[8] == pytest.approx(info["speed"] / 20, rel=1e-6)
    assert 0.2 < obs[8] < 1.0
    car.close()


def test_the_heading_error_is_yaw_minus_the_bearing_of_the_next_checkpoint(path):
    """psi_err = wrap(psi - atan2(y_cp - y, x_cp - x)) (eq. 7): a yaw offset at the start,
    the checkpoint straight ahead on the centerline, reads as itself, sign included."""
    car = Car(path, track=MID, task_kwargs={"yaw_jitter": 0.3})
    seen = []
    for seed in range(4):
        obs, info = car.reset(seed=seed)
        assert (info["x"], info["y"]) == (20.0, 0.0)
        assert obs[9] == pytest.approx(info["yaw"], abs=1e-6)
        seen.append(info["yaw"])
    assert min(seen) < 0 < max(seen)
    car.close()
