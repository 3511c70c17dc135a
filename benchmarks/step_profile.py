"""Where one env step's time goes, per track: the table of issue 34, re-made.

    python benchmarks/step_profile.py --track paper oval [--calls 2000] [--json F]
    python benchmarks/step_profile.py --checkout /tmp/base-beae99c --track paper oval

Microseconds per call, the median over calls (a call during which the process was
descheduled moves the mean, not the median), of ``gymnasium.make(
"mjdrive/TrackDynamicStart-v1", track=T)``:

  env.step            one control step: the sub-steps, the rays once, the task's Python;
                      random actions, resets untimed.
  Physics.step(n)     the dm_control physics' step of the n sub-steps (sensors once), timed
                      inside those same env.step calls (a wrapper on the physics' ``step``).
  mj_kinematics       one call, as in every sub-step (the poses of every body and geom;
                      with the wall pool of mjdrive.suite.walls, not of static ones).
  mj_collision        one call, as in every sub-step (broad and narrow phase).
  mj_sensorPos        the position sensors, once per control step: the 8 rangefinders.
  mj_multiRay         the same 8 rays in one call from the rangefinders' common origin, the
                      car's body excluded, cutoff d_max = 20 m: what the rays could cost.
  the rest            env.step - Physics.step(n), call by call (the median of the
                      differences): task bookkeeping, observation, conversion.

The pieces after ``env.step`` are timed on the states that ``env.step`` visited (restored one
by one: ``--states`` of them), each timed ``--inner`` times in a row and divided, so that the
sub-microsecond ones are above the timer's resolution. ``--checkout DIR`` runs the same
profile on another checkout's mjdrive (a subprocess whose ``PYTHONPATH`` starts with DIR, the
links of ``benchmarks/compare_commits.py`` made where needed), e.g. the issue's beae99c.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path


def _load_pairs():
    """``benchmarks/pairs.py`` beside this file, loaded by path: under ``--checkout`` the
    package ``benchmarks`` on the path is the other checkout's, which may have none."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "_step_profile_pairs", Path(__file__).resolve().with_name("pairs.py")
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pairs = _load_pairs()

ENV_ID = "mjdrive/TrackDynamicStart-v1"
D_MAX = 20.0
N_RAYS = 8
ROWS = (
    ("env_step", "`env.step` (one control step: {n} sub-steps, rays once)"),
    ("physics_step", "`Physics.step({n})`"),
    ("mj_kinematics", "`mj_kinematics`, per sub-step"),
    ("mj_collision", "`mj_collision`, per sub-step"),
    ("mj_sensorPos", "the 8 rangefinders (`mj_sensorPos`), once per step"),
    ("mj_multiRay", "`mj_multiRay` over the same 8 rays, 20 m cutoff"),
    ("rest", "the rest (task bookkeeping, observation, conversion)"),
)


def profile(track: str, calls: int = 2000, states: int = 300, inner: int = 5, seed: int = 0):
    """``{"geoms", "wall_geoms", "substeps", "calls", "states", "us": {row: median µs}}``."""
    import gymnasium
    import mujoco
    import numpy as np

    import mjdrive  # noqa: F401  (registers the ids)

    env = gymnasium.make(ENV_ID, track=track)
    base = env.unwrapped
    physics = base.physics
    model, data = physics.model.ptr, physics.data.ptr
    nsub = int(base._env._n_sub_steps)  # the dm_control env's sub-steps per control step
    rng = np.random.default_rng(seed)
    acts = rng.integers(0, int(env.action_space.n), calls)
    pc = time.perf_counter
    step_us, phys_us, saved = [], [], []
    inner_step = physics.step

    def timed_step(nstep: int = 1) -> None:  # Physics.step timed inside env.step's own call
        t = pc()
        inner_step(nstep)
        phys_us.append(pc() - t)

    keep = max(1, calls // max(states, 1))
    env.reset(seed=seed)
    physics.step = timed_step  # dm_control's Environment.step calls self._physics.step
    try:
        for i, a in enumerate(acts):
            if i % keep == 0 and len(saved) < states:
                saved.append(
                    (data.qpos.copy(), data.qvel.copy(), data.act.copy(), data.ctrl.copy())
                )
            n = len(phys_us)
            t = pc()
            _, _, terminated, truncated, _ = env.step(a)
            step_us.append(pc() - t)
            if len(phys_us) != n + 1:
                raise RuntimeError("env.step did not call Physics.step once: cannot split it")
            if terminated or truncated:
                env.reset()
                del phys_us[n + 1 :]  # a reset's own physics steps (none today) are not a step
    finally:
        del physics.step

    def restore(s) -> None:
        data.qpos[:], data.qvel[:], data.act[:], data.ctrl[:] = s
        physics.forward()  # mj_forward; a pooled model's wall slots move to the car first

    sites = [int(model.sensor_objid[model.sensor(f"range_{i}").id]) for i in range(N_RAYS)]
    car_body = int(model.site_bodyid[sites[0]])
    geomid = np.zeros(N_RAYS, dtype=np.int32)
    dist = np.zeros(N_RAYS)

    def multi_ray() -> None:
        vec = data.site_xmat[sites].reshape(N_RAYS, 3, 3)[:, :, 2].ravel()
        mujoco.mj_multiRay(model, data, data.site_xpos[sites[0]], vec, None, True, car_body,
                           geomid, dist, None, N_RAYS, D_MAX)  # fmt: skip

    pieces = {
        "mj_kinematics": lambda: mujoco.mj_kinematics(model, data),
        "mj_collision": lambda: mujoco.mj_collision(model, data),
        "mj_sensorPos": lambda: mujoco.mj_sensorPos(model, data),
        "mj_multiRay": multi_ray,
    }
    acc: dict[str, list[float]] = {k: [] for k in pieces}
    for s in saved:
        restore(s)
        for name, fn in pieces.items():
            t = pc()
            for _ in range(inner):
                fn()
            acc[name].append((pc() - t) / inner)
    env.close()
    us = {"env_step": 1e6 * float(np.median(step_us)),
          "physics_step": 1e6 * float(np.median(phys_us))}  # fmt: skip
    us.update({k: 1e6 * float(np.median(v)) for k, v in acc.items()})
    # the median of the per-call differences: each env.step less its own Physics.step
    us["rest"] = 1e6 * float(np.median(np.subtract(step_us, phys_us)))
    walls = sum(
        1
        for i in range(model.ngeom)
        if (mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or "").startswith("wall_")
    )
    grid = getattr(physics, "wall_grid", None)  # the wall pool (mjdrive.suite.walls)
    return {"geoms": int(model.ngeom), "wall_geoms": walls, "substeps": nsub, "calls": calls,
            "track_walls": grid.walls.n if grid is not None else walls,
            "states": len(saved), "inner": inner, "us": us}  # fmt: skip


def _geoms(r: dict) -> str:
    """The model's geoms; a wall pool's slots and the track's walls where they differ."""
    walls, track_walls = r["wall_geoms"], r.get("track_walls", r["wall_geoms"])
    if walls == track_walls:
        return f"{r['geoms']} geoms, {walls} of them walls"
    return f"{r['geoms']} geoms, {walls} of them wall slots for the track's {track_walls} walls"


def table(results: dict[str, dict]) -> list[str]:
    """The issue's table: a column per track."""
    tracks = list(results)
    nsub = results[tracks[0]]["substeps"]
    head = " | ".join(f"{t} ({_geoms(r)})" for t, r in results.items())
    lines = [f"| | {head} |", "| --- |" + " --- |" * len(tracks)]
    for key, label in ROWS:
        cells = " | ".join(f"{results[t]['us'][key]:.1f}" for t in tracks)
        lines.append(f"| {label.format(n=nsub)} | {cells} |")
    return lines


def run_in_checkout(root: Path, argv: list[str]) -> int:
    """This profile on ``root``'s mjdrive, in a subprocess (see the module docstring)."""
    if __package__ in (None, ""):  # `python benchmarks/step_profile.py` from the repo root
        sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from benchmarks import compare_commits

    compare_commits.prepare(root, sys.executable)
    env = compare_commits.environment(root)
    env["MJDRIVE_PROFILE_CHECKOUT"] = str(root)
    cmd = [sys.executable, os.path.abspath(__file__), *argv]
    return subprocess.run(cmd, env=env, cwd=root).returncode


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--track", nargs="+", default=["paper", "oval"], choices=["paper", "oval"])
    p.add_argument("--calls", type=int, default=2000, help="env.step calls per track")
    p.add_argument("--states", type=int, default=300, help="states the pieces are timed on")
    p.add_argument("--inner", type=int, default=5, help="calls of a piece per timing")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--checkout", metavar="DIR", help="profile this checkout's mjdrive")
    p.add_argument("--json", metavar="PATH", help="write the figures to PATH")
    p.add_argument("--note", help="a line printed first and kept in the JSON (the conditions)")
    args = p.parse_args(argv)
    if args.checkout:
        i = argv.index("--checkout")
        rest = argv[:i] + argv[i + 2 :]
        if args.json:
            j = rest.index("--json")
            rest[j + 1] = os.path.abspath(rest[j + 1])
        return run_in_checkout(Path(args.checkout).resolve(), rest)

    import mjdrive

    expected = os.environ.get("MJDRIVE_PROFILE_CHECKOUT")
    where = Path(mjdrive.__file__).resolve()
    if expected and Path(expected).resolve() not in where.parents:
        raise SystemExit(f"mjdrive imports from {where}, not from {expected}")
    facts = pairs.machine_facts()
    if args.note:
        print(f"NOTE: {args.note}")
    print(pairs.format_machine(facts))
    print(f"mjdrive from {where.parent}; {ENV_ID}; median over calls, µs per call")
    results = {t: profile(t, args.calls, args.states, args.inner, args.seed) for t in args.track}
    load_end = pairs.load_average()
    r0 = results[args.track[0]]
    print(f"{r0['calls']} env.step calls per track; the pieces on {r0['states']} of their "
          f"states, {args.inner} calls per timing\n")  # fmt: skip
    print("\n".join(table(results)))
    print(f"\nload average at the end: {', '.join(f'{x:.2f}' for x in load_end)}")
    if args.json:
        out = {"machine": facts, "load_average_start": facts["load_average"],
               "load_average_end": load_end, "mjdrive": str(where.parent), "env_id": ENV_ID,
               "settings": vars(args), "tracks": results}  # fmt: skip
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
