"""What one ``--eval-starts`` evaluation costs: N greedy drives at once, with the cars that
ended paused (``TrackVectorEnv.pause``, what ``evaluate_batch`` does) and without (every car
stepped until the last drive ends, as before 2026-12-17).

    PYTHONPATH=. python benchmarks/eval_cost.py --policy pretrained:paper-dynamic \
        --starts 8 --repeats 3 --json eval_cost.json

The two variants alternate (so background load hits them alike) and drive the same starts
with the same weights: their drives must be identical, which the script checks. Reported: CPU
and wall seconds per evaluation (the best repetition of each), the car-steps simulated, and
the ratio. In the actor-learner this evaluation runs in a thread of the actor's process, so
its CPU time is taken from training.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

if __package__ in (None, ""):  # `python benchmarks/eval_cost.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import numpy as np  # noqa: E402
import torch  # noqa: E402
from mjdrive.train.policies.torch_policy import evaluate_batch, load_policy  # noqa: E402

from benchmarks.env_speed import machine  # noqa: E402
from mjdrive import seeds  # noqa: E402
from mjdrive.vector import TrackVectorEnv  # noqa: E402


class _NoPause:
    """The vector env without ``pause``: every car is stepped until the last drive ends."""

    def __init__(self, env: TrackVectorEnv) -> None:
        self._env = env
        self.num_envs = env.num_envs

    def reset(self, **kw):
        return self._env.reset(**kw)

    def step(self, actions):
        return self._env.step(actions)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--policy", default="pretrained:paper-dynamic")
    p.add_argument("--track", default="paper")
    p.add_argument("--starts", type=int, default=8, help="drives at once (--eval-starts)")
    p.add_argument("--seed", type=int, default=0, help="the run seed whose starts are driven")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--time-limit", type=float, default=0.0, help="sim s per drive (0: the task's)")
    p.add_argument("--json", default="")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    policy = load_policy(args.policy)
    env_kw = {"time_limit": args.time_limit} if args.time_limit > 0 else {}
    env = TrackVectorEnv(args.starts, "dynamic_start", args.track,
                         task_kwargs={"random": args.seed + seeds.EVAL_STARTS},
                         environment_kwargs=env_kw, num_threads=1)  # fmt: skip
    variants = {"paused": env, "stepped": _NoPause(env)}
    best: dict[str, dict] = {}
    drives: dict[str, list] = {}
    for rep in range(args.repeats):
        for name, envs in variants.items():
            c, t = time.process_time(), time.perf_counter()
            out = evaluate_batch(policy.act_batch, envs, seed=args.seed + seeds.EVAL_STARTS,
                                 trajectory=False)  # fmt: skip
            cpu, wall = time.process_time() - c, time.perf_counter() - t
            print(f"repetition {rep + 1} {name:8s}: {cpu:6.1f} s CPU {wall:6.1f} s wall")
            drives.setdefault(name, [(r["steps"], r["distance"]) for r in out])
            if name not in best or cpu < best[name]["cpu_s"]:
                steps = [int(r["steps"]) for r in out]
                simulated = sum(steps) if name == "paused" else max(steps) * len(steps)
                best[name] = {"cpu_s": cpu, "wall_s": wall, "car_steps": simulated}
    env.close()
    if drives["paused"] != drives["stepped"]:
        print("the two variants drove differently: a bug", file=sys.stderr)
        return 1
    steps = [s for s, _ in drives["paused"]]
    ratio = best["stepped"]["cpu_s"] / best["paused"]["cpu_s"]
    print(f"machine: {machine()}")
    print(f"{args.starts} drives of {args.policy} on {args.track}: {min(steps)}-{max(steps)} "
          f"steps, {np.mean([d for _, d in drives['paused']]):.0f} m on average")  # fmt: skip
    for name, b in best.items():
        print(f"{name:8s}: {b['cpu_s']:.1f} s CPU, {b['wall_s']:.1f} s wall, "
              f"{b['car_steps']} car-steps simulated")  # fmt: skip
    print(f"stepped / paused CPU: {ratio:.2f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"machine": machine(), "args": vars(args), "best": best,
                       "drive_steps": steps, "stepped_over_paused_cpu": ratio}, f,
                      indent=2)  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
