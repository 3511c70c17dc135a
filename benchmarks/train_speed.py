"""Training throughput: mjdrive.train (sync and async) vs SB3 DQN and the machine's limit.

    python benchmarks/train_speed.py --track paper --steps 15000 --json train_speed.json
    python benchmarks/train_speed.py --steps 2000 --modes sync async --no-sb3   # a smoke run

In one run, at the matched hyperparameters (the trainer's defaults; plain DQN on both sides
since SB3 has no Double DQN; a constant epsilon):

* the pieces: the CPU time of one env step of the trainer's vector env (``mjdrive.vector``,
  one thread, random actions) and
  of one learner update (:class:`mjdrive.train.agent.learner.Learner` on a full replay), per env
  step = per update x gradient_steps / train_freq;
* the limit: ``cores / (env CPU + learner CPU per env step)`` env steps/s, what a trainer
  that keeps ``cores`` cores busy with nothing but env steps and updates would reach;
* our trainer in each ``--modes`` (``sync``; ``async`` = learner process; ``async-thread``)
  and SB3 ``DQN("MlpPolicy")`` on ``gymnasium.make("mjdrive/Track-v1")``: env steps/s and
  updates/s over the training loop (setup and teardown excluded; learning_starts and the final
  checkpoint included, for all);
* the ratios ours / SB3 and ours / limit, ours being the fastest mode;
* the pieces side by side: the same two pieces run at once, in two processes, as a trainer
  runs them. Each may be slower than alone (shared cache, memory bandwidth, clock), so the
  limit they give is what the hardware leaves any 2-process trainer; it is reported, not
  used in ``ours_over_limit``.

``--repeat R`` measures the pieces, our trainer and SB3 R times, interleaved (each repetition
runs them all, one after the other), and reports the repetition with the median ours / limit
(every repetition is in the JSON): on a VM whose speed drifts, a ratio of figures measured
minutes apart says more about the drift than the trainer. Every ratio printed is also the
median of its paired ratios, repetition by repetition (``benchmarks.pairs``), with its spread
(``paired`` in the JSON). ``--json PATH`` writes every figure, the machine and its load
average before and after. Needs ``pip install stable-baselines3`` for the SB3 row
(``--no-sb3`` skips it).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np
import torch

if __package__ in (None, ""):  # `python benchmarks/train_speed.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks import pairs  # noqa: E402

MODES = {
    "sync": ("sync", "process"),
    "async": ("async", "process"),
    "async-thread": ("async", "thread"),
}


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "none"
    return (
        f"{platform.platform()}; python {platform.python_version()}; {cpu}; "
        f"{os.cpu_count()} cpus; torch {torch.__version__}; gpu {gpu}"
    )


def _cfg(track: str, hp: dict, **kw):
    from mjdrive.train.config import TrainConfig

    return TrainConfig(
        track=track,
        torch_threads=hp["threads"],
        device="cpu",
        hidden=hp["hidden"],
        lr=hp["lr"],
        gamma=hp["gamma"],
        batch_size=hp["batch"],
        buffer_size=hp["buffer"],
        learning_starts=hp["starts"],
        train_freq=hp["train_freq"],
        gradient_steps=hp["gradient_steps"],
        target_update_interval=hp["target_updates"],
        double_dqn=False,
        loss="huber",  # SB3's DQN: Huber, 1-step, constant lr (mjdrive-train's defaults differ)
        n_step=1,
        lr_decay_steps=0,
        max_grad_norm=10.0,
        exploration_episodes=0,
        eps_start=hp["eps"],
        eps_min=hp["eps"],
        fine_tune_eps=-1.0,
        max_episodes=0,
        eval_every=0,
        checkpoint_every=10**9,
        tensorboard=False,
        progress=False,
        num_envs=hp["num_envs"],
        env_threads=hp.get("env_threads", 0),
        pin_learner=hp.get("pin_learner", True),
        numpy_actor=hp.get("numpy_actor", True),
        **kw,
    )


def _warm_envs(track: str, num_envs: int):
    """The env piece: the trainer's vector env on one thread, reset and warmed up."""
    from mjdrive.train.actor_learner.envs import make_train_envs
    from mjdrive.train.config import TrainConfig

    envs = make_train_envs(TrainConfig(track=track, num_envs=num_envs, env_threads=1))
    rng = np.random.default_rng(0)
    envs.reset()
    for _ in range(20):
        envs.step(rng.integers(0, 7, num_envs))
    return envs, rng


def env_cost(track: str, num_envs: int, steps: int) -> dict:
    """CPU and wall seconds per env step of the trainer's vector env (``mjdrive.vector``, one
    thread), random actions."""
    envs, rng = _warm_envs(track, num_envs)
    n = max(steps // num_envs, 1)
    c, t = time.process_time(), time.perf_counter()
    for _ in range(n):
        envs.step(rng.integers(0, 7, num_envs))
    cpu, wall = time.process_time() - c, time.perf_counter() - t
    envs.close()
    return {"cpu_s": cpu / (n * num_envs), "wall_s": wall / (n * num_envs)}


def _learner_and_full_replay(hp: dict):
    """The learner piece's setup: the trainer's Learner and a replay of random transitions."""
    from mjdrive.train.agent.learner import Learner
    from mjdrive.train.agent.replay_buffer import ReplayBuffer

    cfg = _cfg("oval", hp)
    size = min(hp["buffer"], 100_000)
    buf = ReplayBuffer(size, 10, seed=0)
    rng = np.random.default_rng(0)
    buf.add(
        rng.random((size, 10)),
        rng.integers(0, 7, size),
        rng.random(size),
        rng.random((size, 10)),
        rng.random(size) < 0.01,
    )
    learner = Learner(cfg, 10, 7)
    return cfg, buf, learner


def learner_cost(hp: dict, n: int) -> dict:
    """CPU and wall seconds of one update of the trainer's Learner (batch sampling included)."""
    cfg, buf, learner = _learner_and_full_replay(hp)
    for _ in range(min(100, n)):
        learner.update(buf.sample(cfg.batch_size))
    c, t = time.process_time(), time.perf_counter()
    for _ in range(n):
        learner.update(buf.sample(cfg.batch_size))
    return {"cpu_s": (time.process_time() - c) / n, "wall_s": (time.perf_counter() - t) / n}


def _learner_piece(hp: dict, ready, go, stop, results) -> None:
    """The learner piece in its own process: updates from ``go`` until ``stop``."""
    torch.set_num_threads(hp["threads"])
    cfg, buf, learner = _learner_and_full_replay(hp)
    for _ in range(50):
        learner.update(buf.sample(cfg.batch_size))
    ready.set()
    go.wait()
    n, c = 0, time.process_time()
    while not stop.is_set():
        learner.update(buf.sample(cfg.batch_size))
        n += 1
    results.put({"cpu_s": (time.process_time() - c) / max(n, 1), "updates": n})


def pieces_side_by_side(track: str, hp: dict, seconds: float) -> dict:
    """CPU seconds per env step and per update with the env piece (this process) and the
    learner piece (a spawned process) running at the same time for ``seconds``."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    ready, go, stop, results = ctx.Event(), ctx.Event(), ctx.Event(), ctx.Queue()
    proc = ctx.Process(target=_learner_piece, args=(hp, ready, go, stop, results), daemon=True)
    proc.start()
    n_envs = hp["num_envs"]
    envs, rng = _warm_envs(track, n_envs)
    try:
        if not ready.wait(120):
            raise RuntimeError("the learner piece did not start within 120 s")
        go.set()
        steps, c, t = 0, time.process_time(), time.perf_counter()
        while time.perf_counter() - t < seconds:
            envs.step(rng.integers(0, 7, n_envs))
            steps += n_envs
        env_cpu = (time.process_time() - c) / steps
        stop.set()
        learner = results.get(timeout=60)
    finally:
        stop.set()
        go.set()
        proc.join(10)
        if proc.is_alive():
            proc.kill()
        envs.close()
    return {"env_cpu_s": env_cpu, "learner_cpu_s": learner["cpu_s"], "updates": learner["updates"]}


def ours(track: str, steps: int, hp: dict, mode: str) -> dict:
    """Env steps/s and updates/s of ``mjdrive.train`` in ``mode`` (see :data:`MODES`)."""
    from mjdrive.train.dqn import train

    loop, backend = MODES[mode]
    tmp = tempfile.mkdtemp(prefix="mjdrive-bench-")
    try:
        r = train(
            _cfg(
                track,
                hp,
                name="bench",
                runs_dir=tmp,
                max_env_steps=steps,
                mode=loop,
                async_learner=backend,
            )
        )
        wall = r["wall_time_this_process"]
        out = {
            "steps_per_s": r["env_steps"] / wall,
            "updates_per_s": r["updates"] / wall,
            "updates_per_env_step": r["updates_per_env_step"],
            "wall_s": wall,
        }
        if loop == "async":  # where the CPU went: the actor's and the learner's thread
            out["actor_cpu_us_per_env_step"] = r["actor_cpu_s"] / r["env_steps"] * 1e6
            out["learner_cpu_ms_per_update"] = r["learner_cpu_s"] / max(r["updates"], 1) * 1e3
            out["actor_wait_s"] = r["actor_wait_s"]
            out["learner_wait_s"] = r["learner_wait_s"]
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def sb3(track: str, steps: int, hp: dict) -> dict:
    import gymnasium as gym
    from stable_baselines3 import DQN

    import mjdrive  # noqa: F401  (registers the ids)

    env = gym.make("mjdrive/Track-v1", task="fixed_start", track=track)
    model = DQN(
        "MlpPolicy",
        env,
        learning_rate=hp["lr"],
        buffer_size=hp["buffer"],
        learning_starts=hp["starts"],
        batch_size=hp["batch"],
        gamma=hp["gamma"],
        train_freq=hp["train_freq"],
        gradient_steps=hp["gradient_steps"],
        # SB3 counts the target period in env steps, ours in gradient updates
        target_update_interval=hp["target_updates"] * hp["train_freq"] // hp["gradient_steps"],
        exploration_initial_eps=hp["eps"],
        exploration_final_eps=hp["eps"],
        max_grad_norm=10.0,
        policy_kwargs={"net_arch": list(hp["hidden"])},
        device="cpu",
        seed=0,
        verbose=0,
    )
    torch.set_num_threads(hp["threads"])  # SB3 may have changed it
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t
    env.close()
    return {"steps_per_s": steps / wall, "updates_per_s": model._n_updates / wall, "wall_s": wall}


def repetition(args, hp: dict) -> dict:
    """The pieces alone, the limit, the pieces side by side and our trainer in each mode."""
    out: dict = {}
    env = env_cost(args.track, hp["num_envs"], min(args.steps, 4000))
    upd = learner_cost(hp, args.updates)
    per_step = upd["cpu_s"] * hp["gradient_steps"] / hp["train_freq"]
    limit = args.cores / (env["cpu_s"] + per_step)
    out.update(
        env_cpu_us_per_step=env["cpu_s"] * 1e6,
        env_wall_us_per_step=env["wall_s"] * 1e6,
        learner_cpu_ms_per_update=upd["cpu_s"] * 1e3,
        learner_wall_ms_per_update=upd["wall_s"] * 1e3,
        learner_cpu_us_per_env_step=per_step * 1e6,
        limit_steps_per_s=limit,
    )
    print(
        f"env ({hp['num_envs']} cars, 1 thread, random actions): {env['cpu_s'] * 1e6:.0f} us "
        f"CPU per env step ({env['wall_s'] * 1e6:.0f} us wall)"
    )
    print(
        f"learner update: {upd['cpu_s'] * 1e3:.2f} ms CPU ({upd['wall_s'] * 1e3:.2f} ms "
        f"wall) = {per_step * 1e6:.0f} us CPU per env step at train_freq {hp['train_freq']}, "
        f"gradient_steps {hp['gradient_steps']}"
    )
    print(
        f"{args.cores}-core limit: {args.cores} / ({env['cpu_s'] * 1e6:.0f} + "
        f"{per_step * 1e6:.0f}) us = {limit:.0f} env steps/s"
    )
    if args.side_by_side > 0:
        sbs = pieces_side_by_side(args.track, hp, args.side_by_side)
        sbs_step = sbs["learner_cpu_s"] * hp["gradient_steps"] / hp["train_freq"]
        sbs_limit = args.cores / (sbs["env_cpu_s"] + sbs_step)
        out["side_by_side"] = {
            "env_cpu_us_per_step": sbs["env_cpu_s"] * 1e6,
            "learner_cpu_ms_per_update": sbs["learner_cpu_s"] * 1e3,
            "limit_steps_per_s": sbs_limit,
        }
        out["side_by_side_limit_steps_per_s"] = sbs_limit
        print(
            f"side by side: env {sbs['env_cpu_s'] * 1e6:.0f} us, learner "
            f"{sbs['learner_cpu_s'] * 1e3:.2f} ms per update: {args.cores} / "
            f"({sbs['env_cpu_s'] * 1e6:.0f} + {sbs_step * 1e6:.0f}) us = {sbs_limit:.0f} env "
            f"steps/s ({sbs_limit / limit:.2f}x the limit)"
        )
    sys.stdout.flush()

    best_mode, best = None, 0.0
    for mode in args.modes:
        r = ours(args.track, args.steps, hp, mode)
        key = mode.replace("-", "_")
        out[f"ours_{key}"] = r
        out[f"ours_{key}_steps_per_s"] = r["steps_per_s"]
        out[f"ours_{key}_over_limit"] = r["steps_per_s"] / limit
        print(
            f"mjdrive.train --mode {mode:12s}: {r['steps_per_s']:8.0f} env steps/s "
            f"{r['updates_per_s']:8.0f} updates/s ({r['updates_per_env_step']:.3f} updates "
            f"per env step; {r['steps_per_s'] / limit:.2f}x the limit)"
        )
        if "actor_cpu_us_per_env_step" in r:
            print(
                f"    actor {r['actor_cpu_us_per_env_step']:.0f} us CPU per env step, learner "
                f"{r['learner_cpu_ms_per_update']:.2f} ms CPU per update; of {r['wall_s']:.1f} "
                f"s the actor waited {r['actor_wait_s']:.1f} s, the learner "
                f"{r['learner_wait_s']:.1f} s"
            )
        sys.stdout.flush()
        if r["steps_per_s"] > best:
            best_mode, best = mode, r["steps_per_s"]
    out.update(ours_mode=best_mode, ours_steps_per_s=best, ours_over_limit=best / limit)
    print(f"ours ({best_mode}) / limit: {best / limit:.2f}x (target >= 0.85)")
    if not args.no_sb3:
        s = sb3(args.track, args.steps, hp)
        out.update(
            sb3=s,
            sb3_steps_per_s=s["steps_per_s"],
            ours_over_sb3=best / s["steps_per_s"],
            sb3_over_limit=s["steps_per_s"] / limit,
        )
        print(
            f"SB3 DQN                    : {s['steps_per_s']:8.0f} env steps/s "
            f"{s['updates_per_s']:8.0f} updates/s ({s['steps_per_s'] / limit:.2f}x the limit)"
        )
        print(f"ours ({best_mode}) / SB3: {best / s['steps_per_s']:.2f}x (target >= 2.0)")
    sys.stdout.flush()
    return out


def paired_ratios(reps: list[dict]) -> dict[str, dict]:
    """Every ratio of the repetitions as the median of its paired ratios (numerator and
    denominator of one repetition, :func:`benchmarks.pairs.ratio`): ``{key: summary}`` for
    ``ours_over_limit``, ``ours_<mode>_over_limit``, ``side_by_side_over_limit``,
    ``sb3_over_limit`` and ``ours_over_sb3``, those every repetition has."""
    keys = {"ours_over_limit": ("ours_steps_per_s", "limit_steps_per_s")}
    for k in reps[0]:
        if k.startswith("ours_") and k.endswith("_steps_per_s") and k != "ours_steps_per_s":
            keys[k.replace("_steps_per_s", "_over_limit")] = (k, "limit_steps_per_s")
    keys["side_by_side_over_limit"] = ("side_by_side_limit_steps_per_s", "limit_steps_per_s")
    keys["sb3_over_limit"] = ("sb3_steps_per_s", "limit_steps_per_s")
    keys["ours_over_sb3"] = ("ours_steps_per_s", "sb3_steps_per_s")
    return {
        key: pairs.ratio([r[num] for r in reps], [r[den] for r in reps])
        for key, (num, den) in keys.items()
        if all(num in r and den in r for r in reps)
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--track", default="oval")
    p.add_argument("--steps", type=int, default=20_000, help="env steps per trainer")
    p.add_argument("--num-envs", type=int, default=None, help="ours (default: config default)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (ours, SB3, pieces)")
    p.add_argument("--env-threads", type=int, default=0, help="ours: env threads (0: the default)")
    p.add_argument(
        "--no-pin-learner",
        action="store_true",
        help="ours: leave the learner process's core to the scheduler (--no-pin-learner)",
    )
    p.add_argument(
        "--no-numpy-actor",
        action="store_true",
        help="ours, async: the actor's greedy actions by torch, not numpy (--no-numpy-actor)",
    )
    p.add_argument("--cores", type=int, default=2, help="cores of the limit (default 2)")
    p.add_argument(
        "--modes",
        nargs="+",
        default=["sync", "async", "async-thread"],
        choices=list(MODES),
        help="our trainer's modes to run",
    )
    p.add_argument("--updates", type=int, default=1000, help="learner updates to time")
    p.add_argument("--eps", type=float, default=0.1, help="constant epsilon for both")
    p.add_argument("--no-sb3", action="store_true", help="skip the SB3 run")
    p.add_argument(
        "--repeat", type=int, default=1, help="repetitions of the pieces and our trainer"
    )
    p.add_argument(
        "--side-by-side",
        type=float,
        default=5.0,
        metavar="SECONDS",
        help="seconds of the pieces side by side (0: skip)",
    )
    p.add_argument("--json", metavar="PATH", help="write every figure to this JSON file")
    args = p.parse_args(argv)
    if args.repeat < 1:
        p.error(f"--repeat must be >= 1, got {args.repeat}")

    from mjdrive.train.config import TrainConfig

    d = TrainConfig()
    hp = dict(
        hidden=d.hidden,
        lr=d.lr,
        gamma=d.gamma,
        batch=d.batch_size,
        buffer=d.buffer_size,
        starts=min(d.learning_starts, args.steps // 4),
        train_freq=d.train_freq,
        gradient_steps=d.gradient_steps,
        target_updates=d.target_update_interval,
        eps=args.eps,
        num_envs=args.num_envs or d.num_envs,
        threads=args.threads,
        env_threads=args.env_threads,
        pin_learner=not args.no_pin_learner,
        numpy_actor=not args.no_numpy_actor,
    )
    torch.set_num_threads(args.threads)
    out: dict = {
        "machine": machine(),
        "machine_facts": pairs.machine_facts(),
        "load_average_start": list(os.getloadavg()),
        "track": args.track,
        "steps": args.steps,
        "hyperparameters": hp,
        "cores": args.cores,
    }
    print(f"machine: {out['machine']}; load average {out['load_average_start']}")
    print(pairs.format_machine(out["machine_facts"]))
    print(f"track {args.track}; {args.steps} env steps per trainer; hyperparameters {hp}")
    sys.stdout.flush()

    reps = []
    for r in range(args.repeat):
        if args.repeat > 1:
            print(f"--- repetition {r + 1} of {args.repeat}")
        reps.append(repetition(args, hp))
    ratios = [rep["ours_over_limit"] for rep in reps]
    median = reps[sorted(range(len(reps)), key=ratios.__getitem__)[(len(reps) - 1) // 2]]
    out.update(median)
    if args.repeat > 1:
        out["repetitions"] = reps
        print(
            f"ours / limit over {args.repeat} repetitions: "
            f"{', '.join(f'{x:.2f}' for x in ratios)}; the reported repetition's "
            f"{median['ours_over_limit']:.2f}"
        )
    paired = out["paired"] = paired_ratios(reps)
    for key, summ in paired.items():
        out[f"{key}_pairs"] = summ["values"]
    print(f"ratios, the median of the {args.repeat} paired ratios (one per repetition):")
    for key, summ in paired.items():
        print(f"  {key:<32} {pairs.format_ratio(summ)}")
    out["load_average_end"] = list(os.getloadavg())
    print(f"load average at the end: {out['load_average_end']}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
