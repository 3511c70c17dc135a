"""Steps per second of the mjdrive envs against raw MuJoCo and a hand-written env.

    PYTHONPATH=. python benchmarks/env_speed.py --track paper --steps 5000 --repeats 3 \
        --json env_speed_paper.json

All variants run on the same MJCF (``mjdrive.scene.get_model_and_assets``), with the same
random action sequence (fixed seed), resetting whenever an episode ends; resets are inside
the timed loop for every variant. Repetitions are interleaved round-robin over the variants
(``benchmarks.pairs.interleave``: so background load hits them alike); each variant's rate is
the best repetition (and the median), and every ratio is the median of the paired ratios,
round by round (``benchmarks.pairs``: a fast moment of one variant against a slow moment of
another moves one pair, not the figure), printed with its min-max and quartiles.

Variants:
  raw        plain mujoco: the same sub-steps per control step and the same sensor trick as
             ``Physics.step``, on the env's own model, the *pooled* one (the wall pool of
             ``mjdrive.suite.walls``: the walls near the car, moved by the env's
             ``control_step``), ctrl from ``ACTION_TABLE``; reset on wall contact (or after
             200 steps, the stall limit) so the visited states resemble the envs' episodes.
             The ratios' "raw" is this row.
  raw_full   the same on the *full* model (every wall box of the MJCF, no pool): what the
             walls cost the physics without the pool.
  minimal    ``benchmarks.minimal_env.MinimalTrackEnv``: raw mujoco + the same 10-float state,
             progress reward and wall termination, hand-written; on the pooled model, as
             the envs (its own copy of the wall pool).
  dm_control ``mjdrive.suite.load("track", "fixed_start")``, ``env.step``.
  gym        ``gymnasium.make("mjdrive/Track-v1")`` (the main figure) and its ``.unwrapped``.
  shimmy     ``DmControlCompatibilityV0`` over the same dm_control env.
  sync2/async2  2-env ``SyncVectorEnv`` / ``AsyncVectorEnv`` of the Gymnasium id, counted in
             env-steps (2 per vector step).
  vector_t1/vector_t2  ``mjdrive.vector.TrackVectorEnv`` with 8 cars (``--vector-envs``) on 1
             and 2 threads, counted in env-steps (8 per vector step; every car's episodes
             autoreset inside ``step``).
  procgen    (``--procgen`` only) ``gymnasium.make("mjdrive/TrackProcgen-v1")`` on
             ``--procgen-tracks`` procedural tracks as long as ``--track``'s loop, every
             track's env built before the timing (``cache_size`` = the tracks): each reset
             draws one. Issue #37's target: ``procgen / gym`` >= 0.8 by CPU time, e.g.
             ``--track technical --procgen`` (a 1.2 km shipped track) or ``--track paper``.
  procgen_vector_t1/t2  (``--procgen`` only) ``mjdrive.vector.ProcgenVectorEnv`` with 8
             cars on the same tracks, 1 and 2 threads, every car's tracks built before the
             timing: what ``mjdrive-train --track procgen`` steps, beside ``vector_t1``.

"single" in the ratios is ``gym`` (``gymnasium.make``), "hand-written" ``minimal``, "raw"
``raw``. ``--json PATH`` writes every figure of the run (rates, ratios with their paired
values and spread, targets, profile, per-call costs), the machine and the load average
before and after to a JSON file.

Why one script of ~590 lines: every variant must run in the same process, interleaved, to be
comparable; a benchmark is read top to bottom, not imported.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import platform
import sys
import time
import timeit

if __package__ in (None, ""):  # `python benchmarks/env_speed.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import gymnasium  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

import mjdrive  # noqa: E402, F401  (registers the Gymnasium ids)
from benchmarks import pairs  # noqa: E402
from benchmarks.minimal_env import MinimalTrackEnv, control_step, load_model, wall_mask  # noqa: E402
from mjdrive import scene, suite  # noqa: E402
from mjdrive.car import ACTION_TABLE, wheel_targets  # noqa: E402
from mjdrive.centerline import load_track  # noqa: E402
from mjdrive.suite.physics import control_step as physics_control_step  # noqa: E402
from mjdrive.suite.physics import read_layout  # noqa: E402
from mjdrive.vector import TrackVectorEnv  # noqa: E402

ENV_ID = "mjdrive/Track-v1"
CONTROL_TIMESTEP = 0.1
RAW_EPISODE_STEPS = 200  # the default stall limit (20 s) in control steps

#: Cars in the ``vector_t*`` variants.
VECTOR_ENVS = 8
#: Variants whose work runs on several threads or processes: their CPU-time rate says
#: nothing about speed, so they are measured (and judged) by wall clock only.
WALL_ONLY = ("async2", "vector_t2", "procgen_vector_t2")
#: ``vector_t2 / gym`` wall-clock target per track (issue 17, on a quiet 2-core machine).
VECTOR_TARGETS = {"paper": 1.7, "oval": 1.5}


def machine() -> dict:
    """The machine and the versions of what is measured."""
    from importlib.metadata import version

    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            cpu = next((ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name")),
                       cpu)  # fmt: skip
    except OSError:
        pass
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
        "load_average": pairs.load_average(),
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "dm_control": version("dm_control"),
        "shimmy": version("shimmy"),
        "gymnasium": gymnasium.__version__,
        "numpy": np.__version__,
        "torch": pairs.machine_facts()["torch"],
    }


def machine_info() -> str:
    m = machine()
    return (
        f"machine: {m['platform']} | cpu: {m['cpu']} | cpus: {m['cpus']} | python "
        f"{m['python']} | mujoco {m['mujoco']} | dm_control {m['dm_control']} | shimmy "
        f"{m['shimmy']} | gymnasium {m['gymnasium']} | numpy {m['numpy']}"
    )


def make_actions(steps: int, seed: int = 0, n_envs: int | None = None) -> np.ndarray:
    rng = np.random.default_rng(seed)
    shape = (steps,) if n_envs is None else (steps, n_envs)
    return rng.integers(0, len(ACTION_TABLE), size=shape)


# ---------------------------------------------------------------------- runners
# Each ``make_*`` builds its env once (untimed) and returns ``run(actions) -> (wall seconds,
# CPU seconds of this process, episodes)``; every ``run`` starts from a seeded reset.


def make_raw(track: str, seed: int = 0, pooled: bool = True):
    # pooled: the env's own model, with the wall pool (mjdrive.suite.walls), the walls near
    # the car, kept there by the env's control step; else the full model (every wall). The
    # rest is raw mujoco.
    if pooled:
        physics = suite.load("track", "fixed_start", task_kwargs={"track": track}).physics
        model, data, pool = physics.model.ptr, physics.data.ptr, physics.wall_pool
        walls = physics.layout.walls
    else:
        model, data, pool = load_model(track, pooled=False)
        walls = read_layout(model).walls
    nsub = int(round(CONTROL_TIMESTEP / model.opt.timestep))
    range_adr = np.array([model.sensor_adr[model.sensor(f"range_{i}").id] for i in range(8)])
    qadr = int(model.jnt_qposadr[model.joint("car_root").id])
    top = float(model.actuator_ctrlrange[0, 1])
    radius = float(model.geom_size[model.geom("wheel_left").id, 0])
    half_track = abs(float(model.body_pos[model.body("wheel_left").id, 1]))
    vadr = int(model.jnt_dofadr[model.joint("car_root").id])
    dt = nsub * model.opt.timestep
    x, y, yaw = load_track(track).start_pose(0.0)
    start = (x, y, scene.CAR_REST_Z, np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2))
    commands = ACTION_TABLE  # through the same drive controller as Physics.apply_action

    def reset():
        mujoco.mj_resetData(model, data)
        data.qpos[qadr : qadr + 7] = start
        if pool is not None:
            pool.move(x, y)
        mujoco.mj_forward(model, data)

    def run(actions):
        episodes, t = 1, 0
        ctrl = data.ctrl
        t0, c0 = time.perf_counter(), time.process_time()
        reset()
        for a in actions:
            w, _, _, z = data.qpos[qadr + 3 : qadr + 7]
            yaw = math.atan2(2 * w * z, 1 - 2 * z * z)
            v = data.qvel[vadr] * math.cos(yaw) + data.qvel[vadr + 1] * math.sin(yaw)
            ctrl[0], ctrl[1] = wheel_targets(commands[a], v, dt, half_track, radius, top)
            hit = physics_control_step(model, data, model.opt, nsub, walls, pool)
            _ = data.sensordata[range_adr]  # what an agent reads
            t += 1
            if hit or t >= RAW_EPISODE_STEPS:
                reset()
                episodes, t = episodes + 1, 0
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    return run


def _gym_loop(env, seed):
    def run(actions):
        episodes = 1
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                env.reset()
                episodes += 1
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    return run


def make_minimal(track: str, seed: int = 0):
    return _gym_loop(MinimalTrackEnv(track), seed)


def make_dm_control(track: str, seed: int = 0):
    env = suite.load("track", "fixed_start", task_kwargs={"track": track, "random": seed})

    def run(actions):
        episodes = 1
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset()
        for a in actions:
            if env.step(a).last():
                env.reset()
                episodes += 1
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    return run


def make_gym(track: str, seed: int = 0, unwrapped: bool = False):
    env = gymnasium.make(ENV_ID, track=track)
    return _gym_loop(env.unwrapped if unwrapped else env, seed)


def make_shimmy(track: str, seed: int = 0):
    from shimmy.dm_control_compatibility import DmControlCompatibilityV0

    env = DmControlCompatibilityV0(
        suite.load("track", "fixed_start", task_kwargs={"track": track, "random": seed})
    )
    return _gym_loop(env, seed)


def _make_vector(track: str, seed: int, asynchronous: bool):
    fns = [lambda: gymnasium.make(ENV_ID, track=track)] * 2
    cls = gymnasium.vector.AsyncVectorEnv if asynchronous else gymnasium.vector.SyncVectorEnv
    env = cls(fns)

    def run(actions):  # actions: (steps, 2); autoreset (next-step mode) resets done envs
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        episodes = 2
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            episodes += int(np.sum(terminated | truncated))
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    run.close = env.close
    run.n_envs = 2
    return run


def make_procgen(track: str, seed: int = 0, num_tracks: int = 10):
    # Procedural tracks of the shipped track's loop length, all built before the timing.
    length = load_track(track).length
    env = gymnasium.make(
        "mjdrive/TrackProcgen-v1", num_tracks=num_tracks, track_length=length,
        cache_size=num_tracks,
    )  # fmt: skip
    env.unwrapped.dm_env.build()
    return _gym_loop(env, seed)


def make_procgen_vector(
    track: str, seed: int = 0, num_tracks: int = 10, num_envs: int = VECTOR_ENVS, threads: int = 1
):
    # mjdrive.vector.ProcgenVectorEnv: each car on its own procedural tracks of the shipped
    # track's loop length, every car's every track built before the timing.
    from mjdrive.vector import ProcgenVectorEnv

    env = ProcgenVectorEnv(
        num_envs, "fixed_start", num_tracks=num_tracks, track_length=load_track(track).length,
        cache_size=num_tracks, num_threads=threads,
    )  # fmt: skip
    for car in env.cars:
        car.dm_env.build()

    def run(actions):  # actions: (steps, num_envs); SAME_STEP autoreset inside step()
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        episodes = num_envs
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            episodes += int(np.sum(terminated | truncated))
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    run.close = env.close
    run.n_envs = num_envs
    return run


def make_sync2(track: str, seed: int = 0):
    return _make_vector(track, seed, asynchronous=False)


def make_async2(track: str, seed: int = 0):
    return _make_vector(track, seed, asynchronous=True)


def _make_track_vector(track: str, seed: int, num_threads: int, num_envs: int):
    env = TrackVectorEnv(num_envs, "fixed_start", track, num_threads=num_threads)

    def run(actions):  # actions: (steps, num_envs); SAME_STEP autoreset inside step()
        t0, c0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        episodes = num_envs
        for a in actions:
            _, _, terminated, truncated, _ = env.step(a)
            episodes += int(np.sum(terminated | truncated))
        return time.perf_counter() - t0, time.process_time() - c0, episodes

    run.close = env.close
    run.n_envs = num_envs
    return run


def make_vector_t1(track: str, seed: int = 0, num_envs: int = VECTOR_ENVS):
    return _make_track_vector(track, seed, 1, num_envs)


def make_vector_t2(track: str, seed: int = 0, num_envs: int = VECTOR_ENVS):
    return _make_track_vector(track, seed, 2, num_envs)


VARIANTS = collections.OrderedDict(
    raw=("raw physics, pooled model (mujoco, same substeps + sensor trick)", make_raw),
    raw_full=(
        "raw physics, full model (every wall, no pool)",
        lambda track, seed=0: make_raw(track, seed, pooled=False),
    ),
    minimal=("hand-written minimal gymnasium.Env", make_minimal),
    dm_control=("dm_control env (mjdrive.suite.load)", make_dm_control),
    gym=("Gymnasium gymnasium.make('mjdrive/Track-v1')  [main]", make_gym),
    gym_unwrapped=(
        "Gymnasium env.unwrapped (TrackEnv, no wrappers)",
        lambda track, seed=0: make_gym(track, seed, unwrapped=True),
    ),
    shimmy=("Shimmy DmControlCompatibilityV0", make_shimmy),
    sync2=("SyncVectorEnv x2 (env-steps/s)", make_sync2),
    async2=("AsyncVectorEnv x2 (env-steps/s)", make_async2),
    vector_t1=(f"mjdrive.vector x{VECTOR_ENVS}, 1 thread (env-steps/s)", make_vector_t1),
    vector_t2=(f"mjdrive.vector x{VECTOR_ENVS}, 2 threads (env-steps/s)", make_vector_t2),
)

#: Variants run only when asked for (``--procgen``).
OPTIONAL_VARIANTS = collections.OrderedDict(
    procgen=("Gymnasium mjdrive/TrackProcgen-v1 (tracks of the same length)", make_procgen),
    procgen_vector_t1=(
        f"mjdrive.vector.ProcgenVectorEnv x{VECTOR_ENVS}, 1 thread (env-steps/s)",
        make_procgen_vector,
    ),
    procgen_vector_t2=(
        f"mjdrive.vector.ProcgenVectorEnv x{VECTOR_ENVS}, 2 threads (env-steps/s)",
        lambda track, seed=0, **kw: make_procgen_vector(track, seed, threads=2, **kw),
    ),
)
ALL_VARIANTS = {**VARIANTS, **OPTIONAL_VARIANTS}


def measure(
    track: str,
    steps: int = 5000,
    repeats: int = 3,
    seed: int = 0,
    variants=None,
    vector_envs: int = VECTOR_ENVS,
    procgen_tracks: int = 10,
) -> dict[str, dict]:
    """Env-steps/s of each variant over ``repeats`` repetitions interleaved round-robin
    (:func:`benchmarks.pairs.interleave`): repetition ``i`` of every variant is round ``i``.

    Two clocks: wall time (``perf_counter``) and this process's CPU time (``process_time``).
    On a shared machine the CPU-time rate is the robust one (time spent descheduled while
    other jobs run does not count); it is meaningless where the work runs on several
    threads or processes (``WALL_ONLY``: AsyncVectorEnv, the 2-thread vector env), so those
    variants use wall time for both. A variant of n envs steps ``steps // n`` times.

    Returns ``{name: {"steps_per_s" (wall, best), "cpu_steps_per_s" (best), "all" (wall
    rates, round by round), "cpu_all" (CPU rates, round by round), "median_steps_per_s",
    "median_cpu_steps_per_s", "episodes"}}``; :func:`ratios` pairs ``all``/``cpu_all`` by
    round.
    """
    names = list(variants or VARIANTS)
    runners = {}
    for name in names:
        make = ALL_VARIANTS[name][1]
        if name.startswith("vector"):
            runners[name] = make(track, seed, num_envs=vector_envs)
        elif name == "procgen":
            runners[name] = make(track, seed, num_tracks=procgen_tracks)
        elif name.startswith("procgen_vector"):
            runners[name] = make(track, seed, num_tracks=procgen_tracks, num_envs=vector_envs)
        else:
            runners[name] = make(track, seed)
    actions: dict[int, np.ndarray] = {}

    def acts_for(run) -> np.ndarray:
        n = getattr(run, "n_envs", 1)
        if n not in actions:
            actions[n] = (make_actions(steps, seed) if n == 1
                          else make_actions(max(1, steps // n), seed, n_envs=n))  # fmt: skip
        return actions[n]

    def rates_of(name, run):
        def one() -> tuple[float, float, int]:
            acts = acts_for(run)
            seconds, cpu, eps = run(acts)
            return acts.size / seconds, acts.size / (seconds if name in WALL_ONLY else cpu), eps

        return one

    try:
        for run in runners.values():  # warm-up (JIT-free, but caches, first resets)
            run(acts_for(run)[:5])
        samples = pairs.interleave(
            {name: rates_of(name, run) for name, run in runners.items()}, repeats
        )
    finally:
        for run in runners.values():
            if hasattr(run, "close"):
                run.close()
    out = {}
    for name, rows in samples.items():
        wall, cpu = [r[0] for r in rows], [r[1] for r in rows]
        out[name] = {
            "steps_per_s": max(wall),
            "cpu_steps_per_s": max(cpu),
            "all": wall,
            "cpu_all": cpu,
            "median_steps_per_s": float(np.median(wall)),
            "median_cpu_steps_per_s": float(np.median(cpu)),
            "episodes": rows[-1][2],
        }
    return out


# ---------------------------------------------------------------------- profile
def profile_dm_step(track: str, steps: int = 2000, seed: int = 0) -> dict[str, float]:
    """Microseconds per piece of one dm_control step, timed with ``perf_counter`` around the
    pieces of ``control.Environment.step`` (same order, same calls).

    Returns ``{piece: (mean, median)}``; the median ignores steps where the process was
    descheduled. Resets are amortised over all steps (mean) and their median is per reset.
    """
    env = suite.load("track", "fixed_start", task_kwargs={"track": track, "random": seed})
    physics, task = env.physics, env.task
    nsub = round(env.control_timestep() / physics.timestep())
    # control.Environment's own step counter and limit, counted here (its fields are private)
    step_limit, step_count = task.time_limit / env.control_timestep(), 0
    keys = (
        "before_step (action -> ctrl)",
        "physics.step (substeps + sensors)",
        "task.after_step (progress, reward terms, diagnostics)",
        "get_reward",
        "get_observation (state)",
        "get_termination + TimeStep",
        "reset (per episode)",
    )
    acc = {k: [] for k in keys}
    pc = time.perf_counter
    env.reset()
    n_reset = 0
    import dm_env

    for a in make_actions(steps, seed):
        t0 = pc()
        task.before_step(a, physics)
        t1 = pc()
        physics.step(nsub)
        t2 = pc()
        task.after_step(physics)
        t3 = pc()
        reward = task.get_reward(physics)
        t4 = pc()
        obs = task.get_observation(physics)
        t5 = pc()
        step_count += 1
        discount = 1.0 if step_count >= step_limit else task.get_termination(physics)
        ts = dm_env.TimeStep(
            dm_env.StepType.MID if discount is None else dm_env.StepType.LAST,
            reward,
            1.0 if discount is None else discount,
            obs,
        )
        t6 = pc()
        for k, v in zip(
            keys[:-1], (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5), strict=True
        ):
            acc[k].append(v)
        if ts.last():
            t7 = pc()
            env.reset()
            step_count = 0
            acc[keys[-1]].append(pc() - t7)
            n_reset += 1
    out = {
        k: (1e6 * sum(v) / steps, 1e6 * float(np.median(v)) if v else 0.0) for k, v in acc.items()
    }
    out["episodes"] = n_reset
    return out


def micro_costs(track: str, number: int = 2000, seed: int = 0) -> dict[str, float]:
    """Microseconds per call of the task/physics pieces on a mid-episode state (best of 5)."""
    from mjdrive.car import validate_action
    from mjdrive.centerline import wrap_angle

    env = suite.load("track", "fixed_start", task_kwargs={"track": track, "random": seed})
    physics, task, tr = env.physics, env.task, env.task.track
    env.reset()
    for _ in range(3):  # drive a little so the car is mid-track
        env.step(0)
    x, y, _ = physics.pose()
    s = float(task.rules.s[0])
    minimal = MinimalTrackEnv(track)
    minimal.reset(seed=seed)
    model, data = physics.model.ptr, physics.data.ptr  # the same model and state
    walls, pool = wall_mask(model), physics.wall_pool
    nsub = round(env.control_timestep() / physics.timestep())
    bit = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)

    def mj_step_sensors_off():
        model.opt.disableflags |= bit
        mujoco.mj_step(model, data, 1)
        model.opt.disableflags &= ~bit

    # Physics items run from a fresh reset (timeit's setup, once per repeat), so each
    # variant simulates the same states: ``physics_n`` control steps from the start.
    physics_n = 20
    physics_items = collections.OrderedDict(
        [
            (
                "mujoco: control_step (5 substeps, sensors once) [raw]",
                lambda: control_step(model, data, nsub, walls, pool),
            ),
            ("mujoco: Physics.step(nsub) (dm_control wrapper)", lambda: physics.step(nsub)),
            ("mujoco: one mj_step, sensors on", lambda: mujoco.mj_step(model, data, 1)),
            ("mujoco: one mj_step, sensors off", mj_step_sensors_off),
        ]
    )
    items = collections.OrderedDict(
        [
            ("Track.project(x, y, s_hint)", lambda: tr.project(x, y, s_hint=s)),
            ("Track.project(x, y) (no hint, reset)", lambda: tr.project(x, y)),
            ("Track.forward_distance", lambda: tr.forward_distance(s, s + 0.1)),
            ("physics.pose()", physics.pose),
            ("physics.ranges()", physics.ranges),
            ("physics.wall_contact()", physics.wall_contact),
            (
                "physics.apply_action(ACTION_TABLE[0], 0.1)",
                lambda: physics.apply_action(ACTION_TABLE[0], 0.1),
            ),
            ("validate_action(np.int64)", lambda: validate_action(np.int64(3))),
            ("wrap_angle(float)", lambda: wrap_angle(0.3)),
            (
                "task.rules.diagnostics (info keys)",
                lambda: task.rules.diagnostics(x, y, 0.0, False, 0),
            ),
            ("task.state (observation)", lambda: task.state(physics)),
            ("task.after_step (whole)", lambda: task.after_step(physics)),
            ("TrackEnv: dict(diagnostics) copy", lambda: dict(task.diagnostics)),
            ("env.reset() (dm_control, per episode)", env.reset),
            ("MinimalTrackEnv.reset()", minimal.reset),
        ]
    )
    out = {}
    for name, fn in physics_items.items():
        best = min(timeit.repeat(fn, setup=env.reset, number=physics_n, repeat=5)) / physics_n
        out[name] = best * 1e6
    env.reset()
    for _ in range(3):
        env.step(0)
    for name, fn in items.items():
        n = number if "reset" not in name else max(1, number // 20)
        best = min(timeit.repeat(fn, number=n, repeat=5)) / n
        out[name] = best * 1e6
    return out


# ---------------------------------------------------------------------- report
#: ``(JSON key, label, numerator, denominator, clock the key reports)`` of every ratio.
RATIOS = (
    ("gym_over_handwritten", "Gymnasium (make) / hand-written", "gym", "minimal", "cpu"),
    ("gym_over_raw", "Gymnasium (make) / raw physics (pooled)", "gym", "raw", "cpu"),
    ("gym_unwrapped_over_handwritten", "Gymnasium (unwrapped) / hand-written", "gym_unwrapped",
     "minimal", "cpu"),
    ("gym_over_gym_unwrapped", "Gymnasium (make) / Gymnasium (unwrapped)", "gym",
     "gym_unwrapped", "cpu"),
    ("handwritten_over_raw", "hand-written / raw physics (pooled)", "minimal", "raw", "cpu"),
    ("dm_control_over_raw", "dm_control / raw physics (pooled)", "dm_control", "raw", "cpu"),
    ("raw_full_over_raw", "raw physics: full model / pooled", "raw_full", "raw", "cpu"),
    ("gym_over_dm_control", "Gymnasium (make) / dm_control", "gym", "dm_control", "cpu"),
    ("shimmy_over_gym", "Shimmy / ours (make)", "shimmy", "gym", "cpu"),
    ("sync2_over_single", "SyncVectorEnv x2 / single (make)", "sync2", "gym", "cpu"),
    ("async2_over_single", "AsyncVectorEnv x2 / single (make)", "async2", "gym", "wall"),
    ("vector_t1_over_single", "mjdrive.vector, 1 thread / single (make)", "vector_t1", "gym",
     "wall"),
    ("vector_t2_over_single", "mjdrive.vector, 2 threads / single (make)", "vector_t2", "gym",
     "wall"),
    ("vector_t2_over_vector_t1", "mjdrive.vector, 2 threads / 1 thread", "vector_t2",
     "vector_t1", "wall"),
    ("procgen_over_gym", "procedural tracks / shipped track (make)", "procgen", "gym", "cpu"),
    ("procgen_vector_t1_over_vector_t1", "ProcgenVectorEnv / TrackVectorEnv, 1 thread",
     "procgen_vector_t1", "vector_t1", "wall"),
    ("procgen_vector_t2_over_procgen_vector_t1", "ProcgenVectorEnv, 2 threads / 1 thread",
     "procgen_vector_t2", "procgen_vector_t1", "wall"),
)  # fmt: skip


def targets(track: str | None) -> dict[str, float]:
    """``{ratio key: minimum}`` of the ratios with a target."""
    out = {"gym_over_handwritten": 0.8, "gym_over_raw": 0.7, "procgen_over_gym": 0.8}
    if track in VECTOR_TARGETS:
        out["vector_t2_over_single"] = VECTOR_TARGETS[track]
    return out


def ratios(results: dict[str, dict], track: str | None = None) -> dict[str, dict]:
    """Every ratio of :data:`RATIOS` the results allow, as the median of the paired ratios
    (repetition ``i`` of the numerator over repetition ``i`` of the denominator, one round
    of the round-robin; :func:`benchmarks.pairs.ratio`): ``{key: {"cpu", "wall" (the paired
    medians), "value" (the clock the key reports), "spread" (its min, max, q1, q3, n),
    "pairs" (its paired ratios), "cpu_pairs", "wall_pairs", "best_of" (the ratio of the
    bests, as before pairs), "target", "met"}}``."""
    goal = targets(track)
    out = {}
    for key, label, num, den, clock in RATIOS:
        if num in results and den in results:
            a, b = results[num], results[den]
            wall = pairs.ratio(a["all"], b["all"])
            cpu = pairs.ratio(a.get("cpu_all", a["all"]), b.get("cpu_all", b["all"]))
            chosen = cpu if clock == "cpu" else wall
            value = chosen["median"]
            best = (a["cpu_steps_per_s"] / b["cpu_steps_per_s"] if clock == "cpu"
                    else a["steps_per_s"] / b["steps_per_s"])  # fmt: skip
            out[key] = {"label": label, "cpu": cpu["median"], "wall": wall["median"],
                        "clock": clock, "value": value,
                        "spread": {k: chosen[k] for k in ("min", "max", "q1", "q3", "n")},
                        "pairs": chosen["values"], "cpu_pairs": cpu["values"],
                        "wall_pairs": wall["values"], "best_of": best,
                        "target": goal.get(key),
                        "met": None if key not in goal else bool(value >= goal[key])}  # fmt: skip
    return out


def ratio_lines(results: dict[str, dict], track: str | None = None) -> list[str]:
    """Ratios by CPU-time rate and by wall-clock rate; each target is judged on the clock
    its ratio reports (CPU time, robust to other jobs; wall clock where threads work)."""
    lines = [f"  {'':<44} {'cpu':>6} {'wall':>7}   spread of the reported clock's pairs"]
    for r in ratios(results, track).values():
        sp = r["spread"]
        line = (
            f"  {r['label']:<44} {r['cpu']:6.3f} {r['wall']:7.3f}   [{r['clock']} "
            f"{sp['min']:.3f}-{sp['max']:.3f}, IQR {sp['q1']:.3f}-{sp['q3']:.3f}, n {sp['n']}]"
        )
        if r["target"] is not None:
            verdict = "MET" if r["met"] else "MISSED  <-- !!"
            other = r["wall"] if r["clock"] == "cpu" else r["cpu"]
            if r["met"] and r["clock"] == "cpu" and other < r["target"]:
                verdict += " (by CPU time; wall-clock ratio misses it)"
            line += f"   target >= {r['target']:.2f} ({r['clock']}): {verdict}"
        lines.append(line)
    return lines


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--track", default="paper", choices=["paper", "oval", "technical"])
    p.add_argument("--steps", type=int, default=5000, help="control steps per repetition")
    p.add_argument(
        "--repeats",
        type=int,
        default=3,
        help="interleaved repetitions; rates: the best; ratios: the median of the pairs",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--skip", nargs="*", default=[], choices=list(VARIANTS), help="variants to leave out"
    )
    p.add_argument(
        "--vector-envs", type=int, default=VECTOR_ENVS, help="cars in the mjdrive.vector variants"
    )
    p.add_argument(
        "--procgen", action="store_true",
        help="also time mjdrive/TrackProcgen-v1 and mjdrive.vector.ProcgenVectorEnv (1 and 2 "
        "threads) on procedural tracks of --track's length",
    )  # fmt: skip
    p.add_argument("--procgen-tracks", type=int, default=10, help="tracks of --procgen")
    p.add_argument("--json", metavar="PATH", help="write every figure of the run to PATH")
    args = p.parse_args(argv)
    if args.vector_envs < 1:
        p.error(f"--vector-envs must be >= 1, got {args.vector_envs}")

    info = machine()
    load_start = pairs.load_average()
    print(machine_info())
    model, _, _ = load_model(args.track, pooled=False)
    nsub = int(round(CONTROL_TIMESTEP / model.opt.timestep))
    pooled = suite.load("track", "fixed_start", task_kwargs={"track": args.track}).physics.model
    print(
        f"track {args.track}: {model.ngeom} geoms ({pooled.ngeom} in the envs' model, the wall "
        f"pool), {model.nsensor} sensors, timestep "
        f"{model.opt.timestep} s, {nsub} substeps per {CONTROL_TIMESTEP} s control step | "
        f"steps {args.steps} x repeats {args.repeats} (interleaved), seed {args.seed}, "
        f"load average {', '.join(f'{x:.2f}' for x in load_start)}"
    )
    names = [n for n in VARIANTS if n not in args.skip] + (
        list(OPTIONAL_VARIANTS) if args.procgen else []
    )
    results = measure(
        args.track, args.steps, args.repeats, args.seed, names, args.vector_envs,
        args.procgen_tracks,
    )  # fmt: skip

    print(
        "\nsteps/s, best of repeats: by this process's CPU time | by wall clock "
        "[every wall repeat] | mean episode length"
    )
    for name, res in results.items():
        n = {"sync2": 2, "async2": 2}.get(name, args.vector_envs if "vector" in name else 1)
        n_steps = n * max(1, args.steps // n)
        reps = ", ".join(f"{x:.0f}" for x in res["all"])
        cpu = "   (wall)" if name in WALL_ONLY else f"{res['cpu_steps_per_s']:9.0f}"
        print(
            f"  {ALL_VARIANTS[name][0]:<54} {cpu} | {res['steps_per_s']:7.0f}  [{reps}]  "
            f"ep~{n_steps / res['episodes']:.0f} steps"
        )
    print(
        "\nratios: the median of the paired ratios, repetition by repetition (each target "
        "judged on the clock in brackets: CPU time where one thread works, robust to other "
        "jobs; wall clock where threads or processes work)"
    )
    lines = ratio_lines(results, args.track)
    print("\n".join(lines))
    missed = [ln.split(" target")[0].strip() for ln in lines if "MISSED" in ln]

    prof = profile_dm_step(args.track, steps=min(args.steps, 3000), seed=args.seed)
    eps = prof.pop("episodes")
    total = sum(v[0] for v in prof.values())
    med_total = sum(v[1] for k, v in prof.items() if not k.startswith("reset"))
    print(
        f"\nprofile of one dm_control step (perf_counter around the pieces, "
        f"{min(args.steps, 3000)} steps, {eps} resets)"
    )
    print(f"  {'piece':<56} {'mean us':>8}  {'share':>6}  {'median us':>9}  {'share':>6}")
    for k, (mean, med) in prof.items():
        med_share = "" if k.startswith("reset") else f"{100 * med / med_total:5.1f}%"
        print(f"  {k:<56} {mean:8.1f}  {100 * mean / total:5.1f}%  {med:9.1f}  {med_share:>6}")
    print(
        f"  {'total (reset amortised in the mean; median: per step)':<56} {total:8.1f}  "
        f"{'':6}  {med_total:9.1f}   -> {1e6 / total:.0f} (mean), "
        f"{1e6 / med_total:.0f} (median) steps/s"
    )
    print("  (reset median is per reset, not per step)")

    print("\nper-call costs of the pieces (timeit, best of 5, us per call)")
    costs = micro_costs(args.track, seed=args.seed)
    for k, v in costs.items():
        print(f"  {k:<66} {v:9.2f}")
    load_end = pairs.load_average()
    print(f"\nload average at the end: {', '.join(f'{x:.2f}' for x in load_end)}")

    if args.json:
        all_ratios = ratios(results, args.track)
        report = {
            "command": " ".join([os.path.basename(sys.argv[0]), *sys.argv[1:]]),
            "machine": info,
            "load_average_start": load_start,
            "load_average_end": load_end,
            "settings": {**vars(args), "control_timestep": CONTROL_TIMESTEP, "substeps": nsub},
            # The ratios issue 17 names, each by the clock it is judged on (see "ratios").
            **{k: all_ratios[k]["value"] for k in all_ratios},
            **{f"{k}_pairs": all_ratios[k]["pairs"] for k in all_ratios},
            "ratios": all_ratios,
            "targets_missed": [k for k, r in all_ratios.items() if r["met"] is False],
            "variants": {k: {"label": ALL_VARIANTS[k][0], **v} for k, v in results.items()},
            "profile_dm_step_us": {"episodes": eps, **{k: {"mean": a, "median": b}
                                                       for k, (a, b) in prof.items()}},
            "micro_costs_us": costs,
        }  # fmt: skip
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
        print(f"\nwrote {args.json}")

    if missed:
        print("\nTARGETS MISSED: " + "; ".join(missed))
    else:
        print("\nall targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
