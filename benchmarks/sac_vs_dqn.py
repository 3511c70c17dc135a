"""SB3 SAC on the continuous action vs our DQN on the discrete one, at the same env-step budget.

    python benchmarks/sac_vs_dqn.py --steps 100000 --json sac_vs_dqn.json

Trains Stable-Baselines3 SAC (its defaults) on ``mjdrive/TrackContinuous-v1`` and the
mjdrive DQN (``mjdrive.train``, the trainer's defaults) on ``mjdrive/TrackFixedStart-v1``,
both on the same track and training protocol, each for the same number of env steps (a
budget in env steps, not wall time, so a busy machine changes the time but not the result).
Then drives each greedily from the fixed start and prints its distance along the track and
whether it completed the lap, for the final policy and for the best of the periodic greedy
evaluations during training (the trainer's ``best.pt``; for SAC the same rule: every
``eval_every`` training episodes, completed first, then distance). Evaluation episodes are
not counted in the budget, for either. Prints the machine; ``--json`` writes everything.
Needs ``pip install "mjdrive[bench]"``. One seed per algorithm: a single run, not a study.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import gymnasium
import numpy as np
import torch
from mjdrive.train.config import TrainConfig
from mjdrive.train.dqn import train as train_dqn
from mjdrive.train.policies.torch_policy import evaluate_policy, load_policy

import mjdrive
from mjdrive.centerline import load_track

ROOT = Path(__file__).resolve().parents[1]


def machine() -> dict:
    """CPU model, cores, load, library versions and the commit, for the record."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(ln.split(":", 1)[1].strip() for ln in f if ln.startswith("model name"))
    except (OSError, StopIteration):
        pass
    try:
        commit = subprocess.run(
            ["git", "-C", str(ROOT), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        commit = "unknown"
    import stable_baselines3

    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpus": os.cpu_count(),
        "load_average": os.getloadavg() if hasattr(os, "getloadavg") else None,
        "python": platform.python_version(),
        "torch": torch.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "mjdrive": mjdrive.__version__,
        "commit": commit,
    }


def _greedy(policy_fn, track: str, continuous: bool) -> dict:
    """One greedy drive from the fixed start (deterministic: one episode says it all)."""
    env = gymnasium.make(
        "mjdrive/TrackContinuous-v1" if continuous else "mjdrive/TrackFixedStart-v1",
        track=track,
    ).unwrapped
    try:
        r = evaluate_policy(policy_fn, env=env, episodes=1, trajectory=False)[0]
    finally:
        env.close()
    out = {k: r[k] for k in ("distance", "completed", "completion_time_min", "steps")}
    if not out["completed"]:
        out["completion_time_min"] = None  # strict JSON: no NaN
    return out


def _key(r: dict) -> tuple:
    """The trainer's best-model order (--best-by fixed): completed, then distance / time."""
    if r["completed"]:
        return (1, 0.0, -r["completion_time_min"])
    return (0, r["distance"], 0.0)


def run_sac(track: str, start: str, steps: int, seed: int, eval_every: int) -> dict:
    """SB3 SAC with its default hyperparameters on the continuous id."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.callbacks import BaseCallback

    env = gymnasium.make("mjdrive/TrackContinuous-v1", task=f"{start}_start", track=track)
    env_id = "mjdrive/TrackContinuous-v1" + ("" if start == "fixed" else f" (task={start}_start)")
    model = SAC("MlpPolicy", env, seed=seed, device="cpu", verbose=0)

    def policy(obs):
        return model.predict(obs, deterministic=True)[0]

    class Evaluate(BaseCallback):
        """Greedy fixed-start drive every ``eval_every`` episodes; keeps the best."""

        def __init__(self):
            super().__init__()
            self.episodes, self.best, self.evals = 0, None, []

        def _on_step(self) -> bool:
            self.episodes += int(np.sum(self.locals["dones"]))
            if self.locals["dones"].any() and self.episodes % eval_every == 0:
                r = _greedy(policy, track, continuous=True)
                r.update(episode=self.episodes, env_steps=self.num_timesteps)
                self.evals.append(r)
                if self.best is None or _key(r) > _key(self.best):
                    self.best = r
            return True

    cb = Evaluate()
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=cb)
    wall = time.perf_counter() - t0
    return {
        "algorithm": "SB3 SAC (defaults)",
        "env_id": env_id,
        "env_steps": int(model.num_timesteps),
        "episodes": cb.episodes,
        "updates": int(model._n_updates),
        "wall_time_s": wall,
        "final": _greedy(policy, track, continuous=True),
        "best_during_training": cb.best,
        "evaluations": len(cb.evals),
    }


def run_dqn(track: str, start: str, steps: int, seed: int, runs_dir: str, overrides: dict) -> dict:
    """The mjdrive DQN, the trainer's defaults but ``overrides``, stopped at ``steps``."""
    cfg = TrainConfig(
        **{
            **overrides,
            "name": f"dqn-{track}-{start}-s{seed}" + ("-overrides" if overrides else ""),
            "runs_dir": runs_dir,
            "seed": seed,
            "device": "cpu",
            "track": track,
            "start": start,
            "max_episodes": 0,  # the env-step budget is the only stop
            "max_env_steps": steps,
            "tensorboard": False,
            "progress": False,
        }
    )
    t0 = time.perf_counter()
    out = train_dqn(cfg)
    wall = time.perf_counter() - t0
    run = Path(out["run_dir"])
    best = out["best_eval"]
    return {
        "algorithm": "mjdrive.train DQN ("
        + (f"defaults but {json.dumps(overrides)}" if overrides else "defaults")
        + ")",
        "env_id": f"mjdrive/Track{start.capitalize()}Start-v1",
        "env_steps": int(out["env_steps"]),
        "episodes": int(out["episodes"]),
        "updates": int(out["updates"]),
        "wall_time_s": wall,
        "final": _greedy(load_policy(run / "checkpoint.pt"), track, continuous=False),
        "best_during_training": None
        if best is None
        else {
            k: best.get(k) if best.get("completed") or k != "completion_time_min" else None
            for k in ("distance", "completed", "completion_time_min", "episode", "env_steps")
        },
        "evaluations": None,
        "run_dir": str(run),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=100_000, help="env steps per algorithm")
    p.add_argument("--track", default="technical", help="shipped track (default technical)")
    p.add_argument(
        "--start",
        choices=("fixed", "dynamic"),
        default="fixed",
        help="training protocol of both (default fixed, the trainer's default)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--eval-every",
        type=int,
        default=100,
        help="SAC: greedy evaluation every this many episodes (the trainer's default --eval-every)",
    )
    p.add_argument("--only", choices=("both", "sac", "dqn"), default="both")
    p.add_argument(
        "--dqn-config",
        default="{}",
        metavar="JSON",
        help="DQN: TrainConfig fields to change from the defaults, e.g. "
        '\'{"eps_unit": "step", "exploration_episodes": 5000, "eps_k_max": 40000}\'',
    )
    p.add_argument("--runs-dir", default="", help="DQN run folder parent (default: a temp dir)")
    p.add_argument("--json", default="", help="write the results here")
    a = p.parse_args(argv)
    if a.steps < 1 or a.eval_every < 1:
        p.error("--steps and --eval-every must be >= 1")
    try:
        overrides = json.loads(a.dqn_config)
        TrainConfig(**overrides).validate()
    except (json.JSONDecodeError, TypeError, ValueError) as e:
        p.error(f"--dqn-config: {e}")
    torch.set_num_threads(1)
    info = {
        "machine": machine(),
        "track": a.track,
        "start": a.start,
        "steps": a.steps,
        "seed": a.seed,
        "command": " ".join([Path(sys.argv[0]).name, *sys.argv[1:]]),
    }
    print(json.dumps(info["machine"]))
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        if a.only in ("both", "dqn"):
            results["dqn"] = run_dqn(
                a.track, a.start, a.steps, a.seed, a.runs_dir or tmp, overrides
            )
            print("dqn", json.dumps(results["dqn"]), flush=True)
        if a.only in ("both", "sac"):
            results["sac"] = run_sac(a.track, a.start, a.steps, a.seed, a.eval_every)
            print("sac", json.dumps(results["sac"]), flush=True)
    info["load_average_end"] = os.getloadavg() if hasattr(os, "getloadavg") else None
    goal = load_track(a.track).goal_s
    print(
        f"\n{a.track} track ({goal:.0f} m lap), {a.start} start, {a.steps} env steps each, "
        "greedy from the fixed start:"
    )
    print(
        f"{'':<6} {'final distance':>15} {'lap':>4} {'best distance':>14} {'lap':>4} "
        f"{'episodes':>9} {'wall (min)':>10}"
    )
    for name, r in results.items():
        f, b = (
            r["final"],
            r["best_during_training"] or {"distance": float("nan"), "completed": False},
        )
        print(
            f"{name:<6} {f['distance']:>13.1f} m {'yes' if f['completed'] else 'no':>4} "
            f"{b['distance']:>12.1f} m {'yes' if b['completed'] else 'no':>4} "
            f"{r['episodes']:>9d} {r['wall_time_s'] / 60:>10.1f}"
        )
    if a.json:
        Path(a.json).write_text(json.dumps({**info, "results": results}, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
