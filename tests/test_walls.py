"""The wall pool (mjdrive.suite.walls): the physics holds only the walls near the car, and
reads and collides exactly as with every wall."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

import mjdrive
from mjdrive.car import D_MAX
from mjdrive.centerline import load_track
from mjdrive.controllers import PurePursuitController
from mjdrive.suite import wall_clearance, walls
from mjdrive.vector import TrackVectorEnv


def _env(track="paper", pooled=True, task="dynamic_start", **task_kwargs):
    saved = walls.ENABLED
    walls.ENABLED = pooled
    try:
        return mjdrive.suite.load(
            "track", task, task_kwargs={"track": track, "random": 3, **task_kwargs}
        )
    finally:
        walls.ENABLED = saved


@pytest.fixture(scope="module")
def paper_pair():
    return _env(), _env(pooled=False)


def _site_reach(physics) -> float:
    """Farthest rangefinder site from the car's origin (m)."""
    data, model = physics.data.ptr, physics.model.ptr
    car = model.body("car").id
    sites = [model.site(f"range_{i}").id for i in range(8)]
    return float(np.max(np.linalg.norm(data.site_xpos[sites] - data.xpos[car], axis=1)))


def test_the_pooled_model_holds_a_tenth_of_the_paper_walls(paper_pair):
    pooled, full = paper_pair
    grid = pooled.physics.wall_grid
    assert grid.walls.n == 1532 == len(full.physics.layout.walls)
    assert pooled.physics.model.ngeom < 200 < 1500 < full.physics.model.ngeom
    assert full.physics.wall_pool is None


def test_every_cell_on_the_track_holds_every_wall_a_ray_or_the_car_can_reach(paper_pair):
    """At points 3 m apart along the paper centerline (7 km), at five offsets across the
    whole corridor: the cell's pool holds every wall whose footprint is within d_max plus
    the rangefinders' offset (a reading) or within the car's reach (a contact)."""
    pooled, _ = paper_pair
    grid = pooled.physics.wall_grid
    track = load_track("paper")
    reach = D_MAX + _site_reach(pooled.physics)
    s = np.arange(0.0, track.length, 3.0)
    heading = track.heading_at(s)
    normal = np.stack([-np.sin(heading), np.cos(heading)], axis=1)
    checked = 0
    for lateral in np.linspace(-track.width / 2, track.width / 2, 5):
        xy = track.point_at(s) + lateral * normal
        for x, y in xy:
            d = grid.walls.distance(x, y)
            near, far = grid.cell_pools(math.floor(x / grid.cell), math.floor(y / grid.cell))
            held = set(near.tolist()) | set(far.tolist())
            assert set(np.flatnonzero(d <= reach).tolist()) <= held
            assert set(np.flatnonzero(d <= 1.0).tolist()) <= set(near.tolist())
            checked += 1
    assert checked > 2000 and grid.overflows == 0


def test_rays_equal_the_full_models_at_poses_all_over_the_track(paper_pair):
    pooled, full = paper_pair
    track = load_track("paper")
    rng = np.random.default_rng(0)
    for s in rng.uniform(0, track.length, 150):
        lateral = rng.uniform(-1.2, 1.2)
        x, y, yaw = track.start_pose(float(s), float(lateral), float(rng.uniform(-3, 3)))
        for env in (pooled, full):
            env.physics.set_pose(x, y, yaw)
            env.physics.forward()
        a, b = pooled.physics.ranges(), full.physics.ranges()
        np.testing.assert_array_equal(_clip(a), _clip(b))
        near = (b >= 0) & (b <= D_MAX)
        np.testing.assert_array_equal(a[near], b[near])  # the readings themselves


def _clip(r, d_max=D_MAX):
    """A reading as the state has it (a miss or a hit beyond d_max reads d_max)."""
    return np.where((r < 0) | (r > d_max), d_max, r)


def test_a_drive_with_crashes_is_bit_identical_to_the_full_model(paper_pair):
    """Observations, rewards, wall contacts and the car's state, step by step, over
    episodes that crash, stall and restart (dynamic starts all over the track)."""
    pooled, full = paper_pair
    rng = np.random.default_rng(1)
    steps = crashes = 0
    for _ in range(8):
        a, b = pooled.reset(), full.reset()
        action = 0
        while True:
            np.testing.assert_array_equal(a.observation["state"], b.observation["state"])
            assert a.reward == b.reward
            np.testing.assert_array_equal(pooled.physics.data.qpos, full.physics.data.qpos)
            assert pooled.physics.hit_wall == full.physics.hit_wall
            if a.last():
                crashes += bool(pooled.task.diagnostics["collision"])
                break
            if rng.random() < 0.2:
                action = int(rng.integers(7))
            a, b = pooled.step(action), full.step(action)
            steps += 1
    assert steps > 150 and crashes >= 3
    assert pooled.physics.wall_pool.rewrites > 8


def test_where_the_pool_skips_the_contact_read_no_wall_is_within_reach(paper_pair):
    """``WallPool.follow`` says "no wall may touch" (and ``control_step`` skips that
    sub-step's contact read) only in sub-cells whose every point is farther than the car's
    reach from every wall of the track: random points of every clear sub-cell of the cells
    along the paper track, against the full wall list. Most of the corridor is clear, so
    the skip is real; the drive above checks the contacts against the full model's."""
    pooled, _ = paper_pair
    grid, pool = pooled.physics.wall_grid, pooled.physics.wall_pool
    c, sub = grid.cell, wall_clearance.SUB
    track = load_track("paper")
    rng = np.random.default_rng(0)
    clear = cells = 0
    for x, y in track.point_at(np.arange(0.0, track.length, 50.0)):
        i, j = math.floor(x / c), math.floor(y / c)
        mask = grid.clear_mask(i, j)
        cells += 1
        for k in range(sub * sub):
            col, row = k % sub, k // sub
            if not (mask >> (col + wall_clearance.STRIDE * row)) & 1:
                continue
            clear += 1
            px, py = (i + (col + rng.random()) / sub) * c, (j + (row + rng.random()) / sub) * c
            assert grid.walls.distance(px, py).min() > grid.contact_reach, (i, j, col, row)
            qpos = pooled.physics.data.qpos.copy()
            qpos[:2] = px, py
            assert pool.follow(qpos) is False
    assert clear > 0.3 * cells * sub * sub
    pooled.reset()  # the pool back on the car


@pytest.mark.parametrize("d_max", [8.0, 45.0])
def test_the_pool_follows_d_max(d_max):
    pooled, full = _env(d_max=d_max), _env(pooled=False, d_max=d_max)
    assert pooled.physics.wall_grid.r_ray > d_max
    track = load_track("paper")
    beyond = 0
    for s in np.linspace(0, track.length, 25, endpoint=False):
        for env in (pooled, full):
            env.physics.set_pose(*track.start_pose(float(s)))
            env.physics.forward()
        a, b = pooled.physics.ranges(), full.physics.ranges()
        np.testing.assert_array_equal(_clip(a, d_max), _clip(b, d_max))
        beyond += int((b > d_max).any())
    assert beyond > 5  # rays that reach past d_max read d_max in both


def test_range_noise_uses_every_wall():
    """Its draws count the rays that hit a wall at any distance, so it needs them all."""
    env = _env(range_noise=0.05)
    assert env.physics.wall_pool is None
    assert env.physics.model.ngeom > 1500


def test_moving_the_car_by_hand_moves_the_pool(paper_pair):
    pooled, full = paper_pair
    track = load_track("paper")
    x, y, yaw = track.start_pose(3000.0)
    for env in (pooled, full):
        q = env.physics.data.qpos
        q[:3] = (x, y, 0.2)
        q[3:7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        env.physics.forward()
    a, b = pooled.physics.ranges(), full.physics.ranges()
    np.testing.assert_array_equal(_clip(a), _clip(b))
    assert ((a > 0) & (a < D_MAX)).sum() >= 4  # the walls beside the car, read


def test_a_copy_gets_its_own_pool(paper_pair):
    pooled, _ = paper_pair
    twin = pooled.physics.copy()
    assert twin.wall_pool is not None and twin.wall_pool.model is twin.model.ptr
    with pytest.raises(ValueError, match="share_model=False"):
        pooled.physics.copy(share_model=True)


def test_the_vector_env_reads_the_full_models_ranges():
    """Each car its own model copy and pool: at every reset of 8 dynamic starts and after
    every step, each car's ranges are what the full model reads at that car's state."""
    full = _env(pooled=False)
    venv = TrackVectorEnv(8, "dynamic_start", "paper", num_threads=2)
    try:
        venv.reset(seed=0)
        rng = np.random.default_rng(0)
        ph = venv.physics
        assert len({id(ph.model_and_data(i)[1]) for i in range(8)}) == 1  # one full data
        for _ in range(12):
            venv.step(rng.integers(0, 7, 8))
            for i in range(8):
                model, data = ph._model(i), ph._datas[i]
                full.physics.data.qpos[:] = data.qpos
                full.physics.forward()
                np.testing.assert_array_equal(_clip(ph.ranges[i]), _clip(full.physics.ranges()))
                assert model.ngeom < 200
    finally:
        venv.close()


def test_frames_show_every_wall(paper_pair):
    """The render model is the full model, holding the pooled physics' state."""
    pooled, full = paper_pair
    pooled.reset()
    model, data = pooled.physics.render_model_data()
    assert model.ngeom == full.physics.model.ngeom
    np.testing.assert_array_equal(data.qpos, pooled.physics.data.qpos)
    np.testing.assert_array_equal(data.sensordata, pooled.physics.data.sensordata)
    car = model.body("car").id
    np.testing.assert_allclose(data.xpos[car], pooled.physics.data.xpos[model.body("car").id])


@pytest.mark.gl
def test_a_pooled_frame_is_the_full_models_frame(paper_pair):
    from mjdrive import render

    pooled, full = paper_pair
    track = load_track("paper")
    pooled.physics.set_pose(*track.start_pose(1234.0))
    full.physics.data.qpos[:] = pooled.physics.data.qpos  # the wheels' angles too
    for env in (pooled, full):
        env.physics.forward()
    for camera in ("chase", "top"):
        a = render.render_frame(pooled.physics, camera, 160, 120, rays=True)
        b = render.render_frame(full.physics, camera, 160, 120, rays=True)
        np.testing.assert_array_equal(a, b)


def test_unpoolable_walls_give_the_full_model():
    xml = """<mujoco><worldbody>
      <geom name="wall_a" type="box" size="1 .1 .5" pos="0 2 .5"/>
      <geom name="wall_b" type="capsule" size=".1 1" pos="0 -2 .5"/>
    </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    assert not walls.poolable(model, walls.wall_ids(model))
    tilted = xml.replace('type="capsule" size=".1 1"', 'type="box" size="1 .1 .5" euler="5 0 0"')
    model = mujoco.MjModel.from_xml_string(tilted)
    assert not walls.poolable(model, walls.wall_ids(model))
    upright = xml.replace('type="capsule" size=".1 1"', 'type="box" size="2 .1 .5" euler="0 0 30"')
    model = mujoco.MjModel.from_xml_string(upright)
    assert walls.poolable(model, walls.wall_ids(model))


@pytest.mark.slow
@pytest.mark.parametrize("track", ["paper", "technical"])
def test_a_scripted_lap_is_bit_identical_to_the_full_model(track):
    """The scripted driver's whole lap, pooled and full side by side."""
    pooled, full = _env(track, task="fixed_start"), _env(track, pooled=False, task="fixed_start")
    pilots = PurePursuitController(track), PurePursuitController(track)
    a, b = pooled.reset(), full.reset()
    steps = 0
    while not a.last():
        act_a, act_b = pilots[0].act(pooled.physics), pilots[1].act(full.physics)
        assert act_a == act_b
        a, b = pooled.step(act_a), full.step(act_b)
        np.testing.assert_array_equal(a.observation["state"], b.observation["state"])
        np.testing.assert_array_equal(pooled.physics.data.qpos, full.physics.data.qpos)
        steps += 1
    assert pooled.task.diagnostics["goal"] and steps > 100


@pytest.mark.gl
def test_dm_controls_render_shows_every_wall(paper_pair):
    pooled, full = paper_pair
    track = load_track("paper")
    pooled.physics.set_pose(*track.start_pose(2500.0))
    full.physics.data.qpos[:] = pooled.physics.data.qpos
    for env in (pooled, full):
        env.physics.forward()
    a = pooled.physics.render(120, 160, camera_id="chase")
    b = full.physics.render(120, 160, camera_id="chase")
    np.testing.assert_array_equal(a, b)
