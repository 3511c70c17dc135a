"""The dm_control domain: specs, sensors, state equations, rewards, protocols, bad input."""

import numpy as np
import pytest

from mjdrive import car as domain
from mjdrive import suite
from mjdrive.centerline import wrap_angle


def _load(task="fixed_start", **kw):
    kw.setdefault("track", "oval")
    return suite.load("track", task, task_kwargs=kw)


@pytest.mark.parametrize("domain_name, task_name", suite.ALL_TASKS)
def test_specs_and_first_observation(domain_name, task_name):
    # the procgen domain generates its tracks (tests/test_procgen_env.py): a short one here
    kwargs = {"track": "oval"} if domain_name == "track" else {"num_tracks": 2, "track_length": 300}
    env = suite.load(domain_name, task_name, task_kwargs=kwargs)
    ts = env.reset()
    state = ts.observation["state"]
    assert state.dtype == np.float32 and state.shape == (10,)
    if task_name.startswith("continuous_"):
        assert env.action_spec().shape == (2,)  # tests/test_continuous.py
    else:
        assert env.action_spec().num_values == 7
    spec = env.observation_spec()["state"]
    assert np.all(state >= spec.minimum) and np.all(state <= spec.maximum)


def test_all_tasks_and_unknown_names():
    tasks = {"fixed_start", "dynamic_start", "continuous_fixed_start", "continuous_dynamic_start"}
    assert set(suite.ALL_TASKS) == {(d, t) for d in ("track", "procgen") for t in tasks}
    # the benchmark (mjdrive-score) is on the track domain's tasks
    assert set(suite.BENCHMARKING) == {("track", t) for t in tasks}
    with pytest.raises(ValueError, match="valid domains: \\['procgen', 'track'\\]"):
        suite.load("car", "fixed_start")
    with pytest.raises(ValueError, match="valid tasks: \\['continuous_dynamic_start', "):
        suite.load("track", "random_start")
    with pytest.raises(ValueError, match="bad task_kwargs"):
        suite.load("track", "fixed_start", task_kwargs={"no_such_option": 1})


def _ray_to_walls(track, x, y, angle, d_max):
    """Analytic distance from (x, y) along `angle` to the wall face polylines."""
    p = np.array([x, y])
    v = np.array([np.cos(angle), np.sin(angle)])
    best = np.inf
    for wall in (track.left_wall, track.right_wall):
        a = wall
        b = np.roll(wall, -1, axis=0)
        e = b - a
        denom = v[0] * e[:, 1] - v[1] * e[:, 0]
        ok = np.abs(denom) > 1e-12
        w = a - p
        t = np.where(ok, (w[:, 0] * e[:, 1] - w[:, 1] * e[:, 0]) / np.where(ok, denom, 1), np.inf)
        u = np.where(ok, (w[:, 0] * v[1] - w[:, 1] * v[0]) / np.where(ok, denom, 1), -1)
        hit = ok & (t > 0) & (u >= 0) & (u <= 1)
        if np.any(hit):
            best = min(best, float(np.min(t[hit])))
    return best if best <= d_max else None


@pytest.mark.parametrize(
    "track_name, s, lateral, yaw_offset",
    [
        ("oval", 20.0, 0.0, 0.0),
        ("oval", 15.0, 0.7, 0.35),
        ("oval", 30.0, -0.8, -0.5),
        ("paper", 3000.0, 0.3, 0.2),
        ("paper", 500.0, -0.5, 0.1),
    ],
)
def test_rangefinders_match_analytic_wall_distances(track_name, s, lateral, yaw_offset):
    env = _load(track=track_name)
    env.reset()
    track = env.task.track
    x, y, yaw = track.start_pose(s, lateral, yaw_offset)
    env.physics.set_pose(x, y, yaw)
    env.physics.forward()
    ranges = env.physics.ranges()
    state = env.task.state(env.physics)
    d_max = env.task.d_max
    checked = 0
    for i in range(8):
        expected = _ray_to_walls(track, x, y, yaw + i * np.pi / 4, d_max)
        if expected is None:
            assert state[i] == 1.0, f"ray {i} should miss (read d_max)"
            continue
        assert ranges[i] == pytest.approx(expected, rel=0.01), f"ray {i}"
        assert state[i] == pytest.approx(expected / d_max, rel=0.01)
        checked += 1
    assert checked >= 4


def test_rangefinders_stay_level_while_the_car_accelerates_and_brakes():
    """The rays must read the planar wall distance while driving, not only at rest.

    With a rocking chassis (skids 15 mm off the ground, pitch +-1.7 deg) the forward ray flew
    over the 1 m walls beyond 15 m when accelerating and hit the floor at 19 m when braking.
    """
    env = _load(stall_time=0.0)
    ts = env.reset()
    track, d_max = env.task.track, env.task.d_max
    braking, compared, far_hits = False, 0, 0
    for _ in range(120):
        heading_error = float(ts.observation["state"][9])
        action = 2 if heading_error > 0.03 else 3 if heading_error < -0.03 else 0
        braking = braking or env.task.diagnostics["speed"] > 11.0
        ts = env.step(1 if braking else action)
        if ts.last() or (braking and env.task.diagnostics["speed"] < 1.0):
            break
        x, y, yaw = env.physics.pose()
        state = ts.observation["state"]
        for i in range(8):
            expected = _ray_to_walls(track, x, y, yaw + i * np.pi / 4, d_max)
            if expected is None:
                assert state[i] == 1.0, f"ray {i} reads {state[i] * d_max:.1f} m, sees no wall"
            else:
                assert state[i] * d_max == pytest.approx(expected, rel=0.02, abs=0.05), f"ray {i}"
                far_hits += expected > 12.0
            compared += 1
    assert braking and compared > 300 and far_hits > 5


def test_miss_reads_one():
    env = _load()
    env.reset()
    # On the oval's straight facing along it, the forward ray sees nothing within d_max.
    state = env.task.state(env.physics)
    assert state[0] == 1.0


def test_speed_and_heading_error_follow_eq_5_to_7():
    env = _load()
    env.reset()
    dt = env.control_timestep()
    for action in [0] * 6 + [2] * 4 + [3] * 4:
        x0, y0, _ = env.physics.pose()
        ts = env.step(action)
        assert not ts.last()
        x1, y1, yaw = env.physics.pose()
        state = ts.observation["state"]
        v = np.hypot(x1 - x0, y1 - y0) / dt
        assert state[8] == pytest.approx(min(v / env.task.v_max, 1.0), abs=1e-5)
        cp = env.task.track.checkpoints[env.task.diagnostics["checkpoint"]]
        psi_goal = np.arctan2(cp[1] - y1, cp[0] - x1)
        assert state[9] == pytest.approx(wrap_angle(yaw - psi_goal), abs=1e-5)
        assert -np.pi < state[9] <= np.pi


def test_wall_hit_pays_collision_and_terminates():
    env = _load()
    env.reset()
    x, y, _ = env.task.track.start_pose(20.0, 0.0)
    env.physics.set_pose(x, y, np.pi / 2)  # facing the left wall, 2 m away
    env.physics.forward()
    for _ in range(50):
        ts = env.step(0)
        if ts.last():
            break
    d = env.task.diagnostics
    assert ts.last() and ts.discount == 0.0
    assert d["collision"] and d["r_col"] == env.task.rewards["collision_penalty"]


def _glancing_hit(env):
    """The car 1 m off the centerline of a straight, 10 m/s at 0.9 rad toward the left wall:
    it touches the wall during the control step and has bounced clear by its end."""
    track = env.task.track
    x, y = track.point_at(300.0)
    h = float(track.heading_at(300.0))
    x, y, yaw = x - np.sin(h), y + np.cos(h), h + 0.9
    env.physics.set_pose(x, y, yaw)
    a = env.physics._qvel_adr
    env.physics.data.qvel[a : a + 2] = 10 * np.cos(yaw), 10 * np.sin(yaw)
    env.physics.forward()


def test_wall_contact_during_sub_steps_is_a_collision():
    env = suite.load("track", "fixed_start")
    env.reset()
    _glancing_hit(env)
    assert not env.physics.wall_contact()
    env.physics.step(5)
    assert env.physics.hit_wall  # touched during a sub-step ...
    assert not env.physics.wall_contact()  # ... but no contact is left at the end
    env.reset()
    _glancing_hit(env)
    ts = env.step(0)
    assert ts.last() and ts.discount == 0.0 and env.task.diagnostics["collision"]


def test_checkpoint_once_then_reverse_pays_r_rev():
    env = _load(stall_time=0.0)
    env.reset()
    cp_rewards = []
    for _ in range(40):
        env.step(0)
        cp_rewards.append(env.task.diagnostics["r_cp"])
        if env.task.diagnostics["checkpoints_passed"] >= 1:
            break
    assert sum(cp_rewards) == env.task.rewards["checkpoint_reward"]
    for _ in range(100):
        env.step(1)  # brake to a stop
        if env.task.diagnostics["speed"] < 0.05:
            break
    passed_at = env.task._cp_ahead[0]
    rev = []
    cp_after = []
    for _ in range(300):
        env.step(6)  # reverse back over the checkpoint
        rev.append(env.task.diagnostics["r_rev"])
        cp_after.append(env.task.diagnostics["r_cp"])
        if env.task.diagnostics["progress"] < passed_at - 1.0:
            break
    assert min(rev) <= env.task.rewards["recross_penalty"] + env.task.rewards["backward_penalty"]
    assert any(r == env.task.rewards["backward_penalty"] for r in rev)
    # Driving forward over it again pays no second checkpoint reward.
    for _ in range(30):
        env.step(0)
        cp_after.append(env.task.diagnostics["r_cp"])
        if env.task.diagnostics["progress"] > env.task.diagnostics["distance"]:
            break
    assert sum(cp_after) == 0.0


def test_goal_pays_r_goal_and_terminates():
    from mjdrive.controllers import PurePursuitController

    env = _load()
    ts = env.reset()
    controller = PurePursuitController(env.task.track)
    total = {k: 0.0 for k in ("r_goal", "r_col", "r_cp", "r_rev", "r_time")}
    ret = 0.0
    while not ts.last():
        ts = env.step(controller.act(env.physics))
        ret += ts.reward
        for k in total:
            total[k] += env.task.diagnostics[k]
    d = env.task.diagnostics
    assert d["goal"] and not d["collision"] and ts.discount == 0.0
    assert d["r_goal"] == env.task.rewards["goal_reward"]
    assert ret == pytest.approx(sum(total.values()))
    assert d["checkpoints_passed"] == len(env.task.track.checkpoint_s)


def _trajectory(seed, task="dynamic_start", steps=200):
    env = _load(task, random=seed)
    rng = np.random.default_rng(seed)
    ts = env.reset()
    out = [ts.observation["state"].copy()]
    for _ in range(steps):
        ts = env.step(int(rng.integers(7)))
        out.append(ts.observation["state"].copy())
        if ts.last():
            ts = env.reset()
            out.append(ts.observation["state"].copy())
    return np.array(out)


def test_same_seed_same_trajectory():
    a, b, c = _trajectory(3), _trajectory(3), _trajectory(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def _data_arrays(data) -> dict:
    """Every array (and number) of an ``MjData``, copied."""
    out = {}
    for name in dir(data):
        value = None if name.startswith("_") else getattr(data, name, None)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
        elif isinstance(value, (int, float)):
            out[name] = np.array(value)
    return out


@pytest.mark.parametrize("track", ["paper", "oval"])
def test_a_reset_leaves_the_data_dm_controls_reset_leaves(track, monkeypatch):
    """``Physics.reset_context`` leaves out the ``mj_forward`` dm_control's ``reset()`` runs
    before ``initialize_episode``: every array of the data after each reset, over a drive
    with crashes and stalls, is bit for bit the one dm_control's ``reset_context`` leaves."""
    from dm_control.rl import control

    from mjdrive.suite.physics import Physics

    def resets(env):
        env.reset()
        rng, out = np.random.default_rng(2), []
        out.append(_data_arrays(env.physics.data.ptr))
        for _ in range(500):
            if env.step(int(rng.integers(7))).last():
                env.reset()
                out.append(_data_arrays(env.physics.data.ptr))
        return out

    ours = resets(_load("dynamic_start", track=track, random=5))
    monkeypatch.setattr(Physics, "reset_context", control.Physics.reset_context)
    theirs = resets(_load("dynamic_start", track=track, random=5))
    assert len(ours) == len(theirs) >= 4
    for k, (a, b) in enumerate(zip(ours, theirs, strict=True)):
        assert a.keys() == b.keys()
        differ = [n for n in a if a[n].tobytes() != b[n].tobytes()]
        assert not differ, f"reset {k}: {differ}"


def test_fixed_start_is_identical_and_dynamic_start_covers_the_track():
    env = _load("fixed_start", track="paper")
    starts = set()
    for _ in range(5):
        ts = env.reset()
        starts.add((env.task.diagnostics["start_arc_length"], *env.physics.pose()))
        assert np.array_equal(ts.observation["state"], env.reset().observation["state"])
    assert len(starts) == 1
    env = _load("dynamic_start", track="paper", random=0)
    s = []
    for _ in range(300):
        env.reset()
        s.append(env.task.diagnostics["start_arc_length"])
    hist, _ = np.histogram(s, bins=20, range=(0, env.task.track.length))
    assert np.all(hist > 0), "dynamic starts should cover every 5 % of the loop"


def test_dynamic_start_period():
    env = _load("dynamic_start", random=1, start_period=3)
    s = []
    for _ in range(9):
        env.reset()
        s.append(env.task.diagnostics["start_arc_length"])
    assert s[0] == s[1] == s[2] and s[3] == s[4] == s[5] and s[0] != s[3]


@pytest.mark.parametrize("action", [7, -1, 2.5, "a", np.zeros(2), None, [1, 2]])
def test_bad_actions_raise_clear_errors(action):
    env = _load()
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("action", [0, np.int64(3), np.array(2), np.array([4]), 5.0])
def test_integer_like_actions_are_accepted(action):
    env = _load()
    env.reset()
    env.step(action)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"start_period": 0}, "start_period"),
        ({"d_max": -1}, "d_max"),
        ({"lateral_jitter": 5.0}, "into a wall"),
        ({"goal_reward": float("nan")}, "goal_reward"),
        ({"friction_range": (1.2, 0.8)}, "friction_range"),
        ({"range_noise": -0.1}, "range_noise"),
        ({"time_limit": 0}, "time_limit"),
    ],
)
def test_bad_config_values_raise_clear_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        _load("dynamic_start", **kwargs)


def test_divergence_ends_the_episode_cleanly():
    env = _load()
    env.reset()
    env.physics.data.qvel[0] = 1e12  # an absurd velocity blows the integrator up
    ts = env.step(0)
    for _ in range(5):
        if ts.last():
            break
        ts = env.step(0)
    assert ts.last() and ts.discount == 0.0
    assert env.task.diagnostics["diverged"]
    ts = env.reset()  # and the env is usable again
    assert np.all(np.isfinite(ts.observation["state"]))


def test_reward_terms_sum_to_reward_every_step():
    env = _load("dynamic_start", random=0)
    rng = np.random.default_rng(0)
    ts = env.reset()
    for _ in range(150):
        ts = env.step(int(rng.integers(7)))
        d = env.task.diagnostics
        assert ts.reward == pytest.approx(
            sum(d[k] for k in ("r_goal", "r_col", "r_cp", "r_rev", "r_time"))
        )
        if ts.last():
            ts = env.reset()


def test_domain_randomisation_changes_physics_per_episode():
    env = _load("fixed_start", random=0, friction_range=(0.5, 1.5), motor_gain_range=(0.5, 1.5))
    frictions = set()
    for _ in range(3):
        env.reset()
        frictions.add(float(env.physics.model.geom_friction[env.physics._wheel_geoms[0], 0]))
    assert len(frictions) == 3
    plain = _load("fixed_start")
    plain.reset()
    assert plain.physics.model.geom_friction[plain.physics._wheel_geoms[0], 0] == 1.0


def test_action_table_matches_eq_3():
    names = domain.ACTION_NAMES
    table = domain.ACTION_TABLE  # (forward speed, curvature, yaw rate)
    assert names == (
        "straight",
        "brake",
        "straight_left",
        "straight_right",
        "turn_left",
        "turn_right",
        "reverse",
    )
    assert table[0, 0] > 0 and table[0, 1] == table[0, 2] == 0
    assert np.all(table[1] == 0)
    assert table[2, 0] > 0 and table[2, 1] > 0 and table[3, 1] == -table[2, 1]
    assert table[4, 0] == 0 and table[4, 2] > 0 and table[5, 2] == -table[4, 2]
    assert table[6, 0] < 0


@pytest.mark.parametrize("action, sign", [(2, 1.0), (3, -1.0), (4, 1.0), (5, -1.0)])
def test_turning_actions_turn_the_right_way(action, sign):
    env = _load(stall_time=0.0)
    env.reset()
    for _ in range(8):
        env.step(0)  # get moving
    yaw0 = env.physics.pose()[2]
    for _ in range(5):
        env.step(action)
    dyaw = wrap_angle(env.physics.pose()[2] - yaw0)
    assert np.sign(dyaw) == sign and abs(dyaw) > 0.2


def test_straight_accelerates_brake_stops_reverse_backs_up():
    env = _load(stall_time=0.0)
    env.reset()
    speeds = []
    for _ in range(20):
        env.step(0)
        speeds.append(env.physics.forward_speed())
    assert np.all(np.diff(speeds) > 0) and speeds[-1] > 5.0
    for _ in range(20):
        env.step(1)
    assert abs(env.physics.forward_speed()) < 0.2
    for _ in range(20):
        env.step(6)
    assert env.physics.forward_speed() < -1.0
