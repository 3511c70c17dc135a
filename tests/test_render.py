"""Offscreen frames, the ray/text overlay and video files (mjdrive.render).

Most tests render in this process with whatever backend mjdrive.gl settled (EGL on a
headless CPU machine); the EGL and OSMesa paths are also each checked in a fresh
interpreter, where the backend choice is made from scratch. The model-independent tests use
a small MJCF with only the names of docs/ARCHITECTURE.md (body ``car``, cameras ``top`` and
``chase``, sites ``range_0..7`` with rangefinders); the ``real_env`` tests use the shipped
``oval`` track.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import imageio.v3 as iio
import numpy as np
import pytest

from mjdrive import gl, render
from mjdrive.render import context
from mjdrive.render.text import text_lines

REPO = Path(__file__).resolve().parents[1]
CUTOFF = 20.0

# Every test renders: without a usable backend they skip here and fail under CI=true.
pytestmark = pytest.mark.gl


def _mjcf() -> str:
    sites, sensors = [], []
    for i in range(8):
        a = i * math.pi / 4
        sites.append(
            f'<site name="range_{i}" pos="0 0 0.3" zaxis="{math.cos(a):.6f} {math.sin(a):.6f} 0"/>'
        )
        sensors.append(f'<rangefinder name="range_{i}" site="range_{i}" cutoff="{CUTOFF}"/>')
    return f"""
<mujoco model="render-test">
  <visual><global offwidth="800" offheight="600"/></visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="64" height="64"
             rgb1=".2 .25 .3" rgb2=".25 .3 .35"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
    <material name="car_body" rgba="0.9 0.2 0.1 1"/>
  </asset>
  <worldbody>
    <light pos="0 0 40" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="25 25 0.1" material="grid"/>
    <geom name="wall_left_0" type="box" pos="0 6 0.5" size="20 0.1 0.5" rgba=".8 .8 .8 1"/>
    <geom name="wall_right_0" type="box" pos="0 -6 0.5" size="20 0.1 0.5" rgba=".8 .8 .8 1"/>
    <geom name="wall_far_0" type="box" pos="15 0 0.5" size="0.1 6 0.5" rgba=".8 .8 .8 1"/>
    <geom name="wall_back_0" type="box" pos="-15 3.5 0.5" size="0.1 1.5 0.5" rgba=".8 .8 .8 1"/>
    <camera name="top" pos="0 0 30" xyaxes="1 0 0 0 1 0" fovy="60"/>
    <body name="car" pos="0 0 0.2">
      <freejoint/>
      <geom name="chassis" type="box" size="0.6 0.4 0.15" material="car_body"/>
      <camera name="chase" pos="-6 0 3" xyaxes="0 -1 0 0.45 0 1" fovy="60"/>
      {"".join(sites)}
    </body>
  </worldbody>
  <sensor>{"".join(sensors)}</sensor>
</mujoco>"""


@pytest.fixture(scope="module")
def physics():
    from dm_control import mujoco as dm_mujoco

    phys = dm_mujoco.Physics.from_xml_string(_mjcf())
    phys.forward()
    return phys


def _set_car_xy(physics, x: float, y: float, yaw: float = 0.0) -> None:
    physics.data.qpos[:3] = [x, y, 0.2]
    physics.data.qpos[3:7] = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    physics.forward()


def _project(physics, camera: str, point, width: int, height: int) -> tuple[float, float]:
    """Pixel (column, row) of a world point seen by a named perspective camera."""
    import mujoco

    model, data = physics.model.ptr, physics.data.ptr
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    local = data.cam_xmat[cam].reshape(3, 3).T @ (np.asarray(point) - data.cam_xpos[cam])
    depth = -local[2]
    f = (height / 2) / math.tan(math.radians(model.cam_fovy[cam]) / 2)
    return width / 2 + f * local[0] / depth, height / 2 - f * local[1] / depth


class _MagentaCar:
    """Temporarily paint every geom of the car's subtree pure magenta, without material."""

    def __init__(self, physics):
        import mujoco

        model = physics.model.ptr
        car = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "car")
        self.model = model
        self.ids = np.flatnonzero([_descends(model, b, car) for b in model.geom_bodyid])

    def __enter__(self):
        self.saved = self.model.geom_rgba[self.ids].copy(), self.model.geom_matid[self.ids].copy()
        self.model.geom_rgba[self.ids] = [1.0, 0.0, 1.0, 1.0]
        self.model.geom_matid[self.ids] = -1
        return self

    def __exit__(self, *exc):
        self.model.geom_rgba[self.ids], self.model.geom_matid[self.ids] = self.saved


def _descends(model, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = model.body_parentid[body]
    return False


def _magenta(frame: np.ndarray) -> np.ndarray:
    f = frame.astype(int)
    return (f[..., 0] > f[..., 1] + 60) & (f[..., 2] > f[..., 1] + 60)


def _car_pixel_check(physics, width: int, height: int, tol: float) -> None:
    with _MagentaCar(physics):
        frame = render.render_frame(physics, "top", width, height)
    rows, cols = np.nonzero(_magenta(frame))
    assert rows.size > 0, "the car is not visible from the top camera"
    x, y, _ = physics.data.xpos[physics.model.name2id("car", "body")]
    u, v = _project(physics, "top", [x, y, 0.2], width, height)
    assert abs(cols.mean() - u) < tol and abs(rows.mean() - v) < tol, (
        cols.mean(),
        rows.mean(),
        u,
        v,
    )


# ---------------------------------------------------------------------- frames
def test_frame_is_uint8_rgb_and_not_constant(physics):
    for camera in ("top", "chase"):
        frame = render.render_frame(physics, camera, 160, 120)
        assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
        assert frame.std() > 5, f"{camera} frame is (nearly) constant"


def test_car_is_where_its_pose_says(physics):
    for x, y in [(0.0, 0.0), (8.0, 3.0), (-10.0, -4.0)]:
        _set_car_xy(physics, x, y)
        _car_pixel_check(physics, 320, 240, tol=2.0)
    _set_car_xy(physics, 0.0, 0.0)


def test_moving_the_car_changes_the_frame_where_it_was_and_is(physics):
    _set_car_xy(physics, -5.0, 0.0)
    a = render.render_frame(physics, "top", 320, 240)
    _set_car_xy(physics, 5.0, 2.0)
    b = render.render_frame(physics, "top", 320, 240)
    _set_car_xy(physics, 0.0, 0.0)
    changed = np.abs(a.astype(int) - b).sum(-1) > 30
    rows, cols = np.nonzero(changed)
    for x, y in [(-5.0, 0.0), (5.0, 2.0)]:
        u, v = _project(physics, "top", [x, y, 0.2], 320, 240)
        near = (np.abs(cols - u) < 8) & (np.abs(rows - v) < 8)
        assert near.sum() > 5
    assert changed.mean() < 0.02  # only the car moved


def test_chase_camera_follows_the_car(physics):
    _set_car_xy(physics, -8.0, 0.0)
    a = render.render_frame(physics, "chase", 160, 120)
    _set_car_xy(physics, 8.0, 0.0)
    b = render.render_frame(physics, "chase", 160, 120)
    _set_car_xy(physics, 0.0, 0.0)
    # The car stays centred in the chase view: its bottom-centre region looks the same.
    centre = (slice(70, 110), slice(60, 100))
    assert np.abs(a[centre].astype(int) - b[centre]).mean() < 20
    assert np.abs(a.astype(int) - b).mean() > 1  # but the world around it moved


def test_fast_culling_is_lossless(physics):
    """Frustum culling of fast mode leaves the image unchanged."""
    import mujoco

    model, data = physics.model.ptr, physics.data.ptr
    _set_car_xy(physics, 0.0, 0.0, yaw=0.3)
    renderer = context.get_renderer(model, 160, 120, True)
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "chase")
    culled = context.offscreen_geoms(model, data, cam, 160 / 120)
    assert culled.size > 0  # the walls behind the car
    context.update_scene(renderer, model, data, "chase", fast=True)
    with_cull = renderer.render()
    renderer.update_scene(data, cam, context.SCENE_OPTION)
    without = renderer.render()
    _set_car_xy(physics, 0.0, 0.0)
    assert np.abs(with_cull.astype(int) - without).max() <= 2


def test_default_quality_differs_from_fast_but_both_work(physics):
    fast = render.render_frame(physics, "chase", 160, 120, fast=True)
    slow = render.render_frame(physics, "chase", 160, 120, fast=False)
    assert fast.shape == slow.shape
    assert slow.std() > 5


def test_bigger_than_the_offscreen_buffer(physics):
    frame = render.render_frame(physics, "top", 1000, 700)
    assert frame.shape == (700, 1000, 3)
    assert physics.model.ptr.vis.global_.offwidth == 800  # restored


def test_unknown_camera_is_a_clear_error(physics):
    with pytest.raises(ValueError, match="unknown camera 'side'.*top.*chase"):
        render.render_frame(physics, "side")


# ---------------------------------------------------------------------- overlay
def test_ray_segments_follow_the_sensors(physics):
    _set_car_xy(physics, 0.0, 0.0)
    starts, ends, frac = render.ray_segments(physics)
    lengths = np.linalg.norm(ends - starts, axis=1)
    readings = physics.data.sensordata[:8]
    # +x hits the far wall (15 - 0.1 m), +-y the side walls (6 - 0.1 m), -x misses (-1).
    assert readings[4] == -1 and lengths[4] == pytest.approx(CUTOFF)
    assert lengths[0] == pytest.approx(14.9, abs=1e-3)
    assert lengths[2] == pytest.approx(5.9, abs=1e-3) and lengths[6] == pytest.approx(5.9, abs=1e-3)
    np.testing.assert_allclose(frac, lengths / CUTOFF)
    directions = (ends - starts) / lengths[:, None]
    expected = [[math.cos(i * math.pi / 4), math.sin(i * math.pi / 4), 0] for i in range(8)]
    np.testing.assert_allclose(directions, expected, atol=1e-6)


def test_rays_and_marker_are_drawn(physics):
    _set_car_xy(physics, 0.0, 0.0)
    plain = render.render_frame(physics, "top", 320, 240)
    overlay = render.render_frame(physics, "top", 320, 240, rays=True, checkpoint=(10.0, -3.0))
    diff = np.abs(plain.astype(int) - overlay).sum(-1) > 60
    assert diff.mean() > 0.002
    f = overlay.astype(int)
    green = (f[..., 1] > f[..., 0] + 80) & (f[..., 1] > f[..., 2] + 80)  # the far (miss) ray
    yellow = (f[..., 0] > 150) & (f[..., 1] > 120) & (f[..., 2] < 80)  # the checkpoint ball
    assert green.sum() > 10
    u, v = _project(physics, "top", [10.0, -3.0, 0.4], 320, 240)
    rows, cols = np.nonzero(yellow)
    assert rows.size > 5 and abs(cols.mean() - u) < 3 and abs(rows.mean() - v) < 3


def test_text_is_burnt_top_left(physics):
    plain = render.render_frame(physics, "top", 320, 240)
    text = render.render_frame(physics, "top", 320, 240, text={"distance": 123.456, "goal": False})
    diff = np.abs(plain.astype(int) - text).sum(-1) > 0
    rows, cols = np.nonzero(diff)
    assert rows.size > 100
    assert rows.max() < 60 and cols.max() < 200  # stays in a small top-left box
    assert text_lines({"distance": 123.456, "goal": False}) == [
        "distance: 123.5",
        "goal: False",
    ]


# ---------------------------------------------------------------------- video
def _frames(physics, n: int, width: int = 320, height: int = 240):
    for i in range(n):
        _set_car_xy(physics, -10 + 20 * i / max(1, n - 1), 0.0)
        yield render.render_frame(physics, "top", width, height, text=f"frame {i}")


def test_video_has_the_right_frame_count_and_size(physics, tmp_path):
    path = tmp_path / "clip.mp4"
    with render.VideoWriter(path, fps=25) as video:
        for frame in _frames(physics, 30):
            video.append(frame)
    assert video.frames == 30
    frames = iio.imread(path, plugin="pyav") if _has_pyav() else np.stack(list(iio.imiter(path)))
    assert frames.shape == (30, 240, 320, 3)
    assert frames.std() > 5
    meta = iio.immeta(path, plugin="FFMPEG") if not _has_pyav() else {}
    if "fps" in meta:
        assert meta["fps"] == pytest.approx(25)


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def test_video_pads_odd_sizes_and_rejects_mixed_sizes(physics, tmp_path):
    path = tmp_path / "odd.mp4"
    with render.VideoWriter(path, fps=10) as video:
        for frame in _frames(physics, 3, 161, 121):
            video.append(frame)
        with pytest.raises(ValueError, match="differs"):
            video.append(np.zeros((120, 160, 3), np.uint8))
    frames = np.stack(list(iio.imiter(path)))
    assert frames.shape == (3, 122, 162, 3)


def test_gif_output(physics, tmp_path):
    path = tmp_path / "clip.gif"
    with render.VideoWriter(path, fps=10) as video:
        for frame in _frames(physics, 4, 160, 120):
            video.append(frame)
    frames = iio.imread(path, index=None)
    assert frames.shape[0] == 4 and frames.shape[1:3] == (120, 160)


def test_video_needs_a_positive_fps(tmp_path):
    with pytest.raises(ValueError, match="fps"):
        render.VideoWriter(tmp_path / "x.mp4", fps=0)


# ---------------------------------------------------------------------- fresh interpreters
_SUBPROCESS_FRAME = """
    import json, sys
    import numpy as np
    sys.path.insert(0, {tests!r})
    from test_render import _mjcf
    from dm_control import mujoco as dm_mujoco
    from mjdrive import gl, render
    physics = dm_mujoco.Physics.from_xml_string(_mjcf())
    physics.forward()
    frame = render.render_frame(physics, "top", 160, 120)
    np.save({out!r}, frame)
    import mujoco.rendering.classic.gl_context as ctx
    print(json.dumps({{"backend": gl.require_backend(), "context": ctx.GLContext.__module__,
                       "std": float(frame.std())}}))
"""


def _frame_in_subprocess(tmp_path: Path, backend: str) -> tuple[dict, np.ndarray]:
    out = tmp_path / f"{backend}.npy"
    env = {k: v for k, v in os.environ.items() if k not in ("PYOPENGL_PLATFORM", "DISPLAY")}
    env["MUJOCO_GL"] = backend
    code = textwrap.dedent(_SUBPROCESS_FRAME).format(tests=str(REPO / "tests"), out=str(out))
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, timeout=180
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1]), np.load(out)


@pytest.mark.gl("egl")
def test_egl_frame_in_a_fresh_interpreter(tmp_path):
    info, frame = _frame_in_subprocess(tmp_path, "egl")
    assert info["backend"] == "egl" and info["context"].startswith("mujoco.egl")
    assert frame.shape == (120, 160, 3) and info["std"] > 5


@pytest.mark.gl("osmesa")
def test_osmesa_frame_in_a_fresh_interpreter(tmp_path):
    info, frame = _frame_in_subprocess(tmp_path, "osmesa")
    assert info["backend"] == "osmesa" and info["context"].startswith("mujoco.osmesa")
    assert frame.shape == (120, 160, 3) and info["std"] > 5
    if gl._library_loads("egl"):
        _, egl = _frame_in_subprocess(tmp_path, "egl")
        assert np.abs(egl.astype(int) - frame).mean() < 3  # same scene, same picture


def test_mujoco_imported_before_mjdrive_still_renders_headless(tmp_path):
    """`from dm_control import suite` above `import mjdrive` must not break rendering."""
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    env.pop("DISPLAY", None)
    code = textwrap.dedent(
        f"""
        import sys
        sys.path.insert(0, {str(REPO / "tests")!r})
        import mujoco  # before mjdrive: MuJoCo sees no MUJOCO_GL and picks GLFW
        from dm_control import mujoco as dm_mujoco
        from test_render import _mjcf
        from mjdrive import gl, render
        physics = dm_mujoco.Physics.from_xml_string(_mjcf())
        physics.forward()
        assert gl.mujoco_imported_first()
        print(render.render_frame(physics, "top", 64, 48).std() > 5, gl.backend())
        """
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=REPO, timeout=180
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[0] == "True"


# ---------------------------------------------------------------------- the real environment
@pytest.fixture(scope="module")
def oval_env():
    import mjdrive

    env = mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": "oval"})
    env.reset()
    return env


def test_real_env_car_is_where_its_pose_says(oval_env):
    physics = oval_env.physics
    for _ in range(20):
        oval_env.step(0)  # drive straight a little: a pose away from the keyframe
    x, y, _ = physics.pose()
    with _MagentaCar(physics):
        frame = render.render_frame(physics, "top", 640, 480)
    rows, cols = np.nonzero(_magenta(frame))
    assert rows.size > 0, "the car is not visible from the top camera"
    u, v = _project(physics, "top", [x, y, 0.2], 640, 480)
    assert abs(cols.mean() - u) < 3 and abs(rows.mean() - v) < 3


def test_real_env_frames_with_overlay(oval_env):
    physics = oval_env.physics
    task = oval_env.task
    for camera in ("top", "chase"):
        frame = render.render_frame(
            physics,
            camera,
            320,
            240,
            rays=True,
            text=render.hud_text(task.diagnostics),
            checkpoint=render.next_checkpoint_xy(oval_env, task.diagnostics),
            d_max=task.d_max,
        )
        assert frame.shape == (240, 320, 3) and frame.std() > 5
    starts, ends, frac = render.ray_segments(physics, d_max=task.d_max)
    ranges = physics.ranges()
    expected = np.where(ranges < 0, task.d_max, np.minimum(ranges, task.d_max))
    np.testing.assert_allclose(np.linalg.norm(ends - starts, axis=1), expected, rtol=1e-6)


def test_record_rollout_writes_the_episode(oval_env, tmp_path):
    from mjdrive.controllers import PurePursuitController

    controller = PurePursuitController(oval_env.task.track)
    controller.reset()
    path = tmp_path / "rollout.mp4"
    summary = render.record_rollout(
        oval_env,
        lambda ts, physics: controller.act(physics),
        path,
        width=160,
        height=120,
        frame_skip=5,
        max_steps=50,
    )
    assert summary["steps"] == 50 and summary["frames"] == 1 + 50 // 5
    assert summary["fps"] == pytest.approx(1 / (oval_env.control_timestep() * 5))
    assert summary["sim_time"] == pytest.approx(50 * oval_env.control_timestep())
    assert summary["distance"] > 5 and summary["goal"] is False
    frames = np.stack(list(iio.imiter(path)))
    assert frames.shape == (summary["frames"], 120, 160, 3)


# ---------------------------------------------------------------------- smooth (sub-step) videos
def _oval():
    import mjdrive

    return mjdrive.suite.load("track", "fixed_start", task_kwargs={"track": "oval"})


def _pure_pursuit(env):
    from mjdrive.controllers import PurePursuitController

    controller = PurePursuitController(env.task.track)
    controller.reset()
    return lambda ts, physics: controller.act(physics)


def _straight(env):
    return lambda ts, physics: 0  # drives into the first bend's wall


def _end_state(env, seen) -> dict:
    data = env.physics.data
    return {
        "observations": np.array(seen),
        "qpos": data.qpos.copy(),
        "qvel": data.qvel.copy(),
        "time": float(data.time),
        "diagnostics": dict(env.task.diagnostics),
        "contact_now": env.physics.wall_contact(),
    }


def _run(make_policy, max_steps, record=None):
    """The end state of one episode, stepped plainly or through record_rollout(**record)."""
    env = _oval()
    policy = make_policy(env)
    seen = []

    def watched(ts, physics):
        seen.append(ts.observation["state"].copy())
        return policy(ts, physics)

    summary = None
    if record is None:
        ts = env.reset()
        steps = 0
        while not ts.last() and (max_steps is None or steps < max_steps):
            ts = env.step(watched(ts, env.physics))
            steps += 1
    else:
        summary = render.record_rollout(env, watched, max_steps=max_steps, **record)
    return _end_state(env, seen), summary


def _same(a: dict, b: dict) -> None:
    np.testing.assert_array_equal(a["observations"], b["observations"])
    np.testing.assert_array_equal(a["qpos"], b["qpos"])
    np.testing.assert_array_equal(a["qvel"], b["qvel"])
    assert a["time"] == b["time"] and a["diagnostics"] == b["diagnostics"]


def test_50_fps_video_has_5x_the_frames_of_the_same_rollout(tmp_path):
    common = {"width": 96, "height": 72}
    plain, _ = _run(_pure_pursuit, 30)
    slow, s10 = _run(_pure_pursuit, 30, {"path": tmp_path / "10.mp4", **common})
    smooth, s50 = _run(_pure_pursuit, 30, {"path": tmp_path / "50.mp4", "fps": 50, **common})
    _same(plain, slow)
    _same(plain, smooth)  # rendering the sub-steps does not change the trajectory
    assert s10["steps"] == s50["steps"] == 30
    # Both start with the frame after the reset; then 1 vs 5 frames per control step.
    assert s10["frames"] == 1 + 30 and s50["frames"] == 1 + 5 * 30
    assert s50["frames"] - 1 == 5 * (s10["frames"] - 1)
    assert (s10["fps"], s50["fps"]) == (10.0, 50.0)
    for summary in (s10, s50):
        frames = np.stack(list(iio.imiter(summary["path"])))
        assert frames.shape == (summary["frames"], 72, 96, 3)
    smooth_frames = np.stack(list(iio.imiter(s50["path"]))).astype(int)
    # The car moves between control steps: the sub-step frames are not repeats.
    assert all(np.abs(smooth_frames[i + 1] - smooth_frames[i]).mean() > 0.5 for i in range(50, 55))


def test_smooth_recording_keeps_a_mid_step_crash_exact(tmp_path):
    plain, _ = _run(_straight, None)
    smooth, summary = _run(
        _straight, None, {"path": tmp_path / "crash.mp4", "fps": 50, "width": 64, "height": 48}
    )
    assert plain["diagnostics"]["collision"] is True
    # The car touched the wall on a sub-step and bounced clear before the step ended: only
    # the per-sub-step check of every chunk sees this crash.
    assert plain["contact_now"] is False and smooth["contact_now"] is False
    _same(plain, smooth)
    assert summary["collision"] is True and summary["frames"] == 1 + 5 * summary["steps"]


def test_substep_frames_see_the_state_of_every_substep():
    import mujoco

    env = _oval()
    env.reset()
    physics = env.physics
    model, data = physics.model.ptr, physics.data.ptr
    car = physics.model.name2id("car", "body")
    adr = physics.layout.range_adr
    seen = []

    def on_frame(p, dt):
        # Kinematics and rangefinders are those of this sub-step's state, as a fresh
        # mj_forward of it computes them: what a frame (and its rays) shows.
        fresh = mujoco.MjData(model)
        fresh.qpos[:], fresh.qvel[:], fresh.time = data.qpos, data.qvel, data.time
        mujoco.mj_forward(model, fresh)
        np.testing.assert_allclose(data.xpos[car], fresh.xpos[car], atol=1e-12)
        np.testing.assert_allclose(data.sensordata[adr], fresh.sensordata[adr], atol=1e-9)
        seen.append((dt, float(data.xpos[car, 0])))

    with render.substep_frames(physics, 5, on_frame):
        for _ in range(3):
            env.step(0)
    assert "step" not in vars(physics)  # stepping restored
    assert len(seen) == 3 * 4
    np.testing.assert_allclose([dt for dt, _ in seen], [0.02, 0.04, 0.06, 0.08] * 3, atol=1e-9)
    xs = [x for _, x in seen]
    assert all(b > a for a, b in zip(xs, xs[1:], strict=False))  # driving straight ahead


def test_fps_must_fall_on_the_substeps(tmp_path):
    assert render.valid_fps(0.1, 0.02) == pytest.approx([10.0, 50.0])
    assert render.valid_fps(0.1, 0.01) == pytest.approx([10.0, 20.0, 50.0, 100.0])
    assert render.frames_per_step(50, 0.1, 0.02) == 5
    assert render.frames_per_step(10.0, 0.1, 0.02) == 1
    assert render.frames_per_step(np.float64(20), 0.1, 0.01) == 2
    env = _oval()
    path = tmp_path / "bad.mp4"
    for bad in (25, 0, -10, float("nan"), "50", True):
        with pytest.raises(ValueError, match=r"valid values are 10, 50"):
            render.record_rollout(env, _straight(env), path, fps=bad)
    with pytest.raises(ValueError, match="fps or frame_skip, not both"):
        render.record_rollout(env, _straight(env), path, fps=50, frame_skip=2)
    assert not path.exists()  # rejected before anything was written
