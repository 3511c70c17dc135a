"""Training throughput: mjdrive.train vs Stable-Baselines3 DQN, matched hyperparameters.

    python benchmarks/train_speed.py                 # oval track, 20 000 env steps each
    python benchmarks/train_speed.py --track paper --steps 30000 --threads 1 2

Prints the machine, then for each torch thread count: the raw env step rate (random actions,
no learning), the learner's update rate alone, our trainer's env steps/s and updates/s at its
default settings (several in-process envs, batched action selection), and SB3 DQN on the same
Gymnasium id with the same MLP, batch size, train_freq, gradient_steps, buffer size,
learning_starts, learning rate, gamma, grad clipping, target update period and a matched
constant epsilon; then the ratio ours / SB3. Needs ``pip install stable-baselines3``
(``--no-deps`` keeps an installed torch).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import sys
import tempfile
import time

import numpy as np
import torch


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
    return (f"{platform.platform()}; python {platform.python_version()}; {cpu}; "
            f"{os.cpu_count()} cpus; torch {torch.__version__}; gpu {gpu}")


def env_rate(track: str, steps: int) -> float:
    """Raw env steps/s with random actions (no learner)."""
    from mjdrive.train.evaluate import make_env

    env = make_env(track, "fixed", seed=0)
    rng = np.random.default_rng(0)
    env.reset()
    t = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(int(rng.integers(7)))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t)


def update_rate(hidden, batch: int, n: int = 2000, double: bool = False) -> float:
    """Learner-only gradient updates/s (same code path as the trainer)."""
    import torch.nn.functional as F
    from mjdrive.train.q_network import QNetwork, td_target
    from mjdrive.train.replay_buffer import ReplayBuffer

    buf = ReplayBuffer(100_000, 10, seed=0)
    rng = np.random.default_rng(0)
    buf.add(rng.random((100_000, 10)), rng.integers(0, 7, 100_000), rng.random(100_000),
            rng.random((100_000, 10)), rng.random(100_000) < 0.01)
    q, qt = QNetwork(10, 7, hidden), QNetwork(10, 7, hidden)
    opt = torch.optim.Adam(q.parameters(), lr=1e-4, fused=True)

    def step():
        b = buf.sample(batch)
        o, a = torch.from_numpy(b["obs"]), torch.from_numpy(b["actions"])
        y = td_target(q, qt, torch.from_numpy(b["rewards"]), torch.from_numpy(b["next_obs"]),
                      torch.from_numpy(b["dones"]), 0.99, double)
        loss = F.smooth_l1_loss(q(o).gather(1, a[:, None]).squeeze(1), y)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(q.parameters(), 10.0)
        opt.step()

    for _ in range(100):
        step()
    t = time.perf_counter()
    for _ in range(n):
        step()
    return n / (time.perf_counter() - t)


def ours(track: str, steps: int, hp: dict, num_envs: int, threads: int) -> tuple[float, float]:
    from mjdrive.train.config import TrainConfig
    from mjdrive.train.dqn import train

    tmp = tempfile.mkdtemp(prefix="mjdrive-bench-")
    try:
        cfg = TrainConfig(
            name="bench", runs_dir=tmp, track=track, num_envs=num_envs, torch_threads=threads,
            device="cpu", hidden=hp["hidden"], lr=hp["lr"], gamma=hp["gamma"],
            batch_size=hp["batch"], buffer_size=hp["buffer"], learning_starts=hp["starts"],
            train_freq=hp["train_freq"], gradient_steps=hp["gradient_steps"],
            target_update_interval=hp["target_updates"], double_dqn=False,
            max_grad_norm=10.0, exploration_episodes=0, eps_start=hp["eps"],
            eps_min=hp["eps"], fine_tune_eps=-1.0, max_episodes=0, max_env_steps=steps,
            eval_every=0, checkpoint_every=10**9, tensorboard=False, progress=False)
        t = time.perf_counter()
        r = train(cfg)
        wall = time.perf_counter() - t
        return r["env_steps"] / wall, r["updates"] / wall
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def sb3(track: str, steps: int, hp: dict, threads: int) -> tuple[float, float]:
    import gymnasium as gym
    from stable_baselines3 import DQN

    import mjdrive  # noqa: F401  (registers the ids)

    env = gym.make("mjdrive/Track-v1", task="fixed_start", track=track)
    env = gym.wrappers.FlattenObservation(env) if isinstance(
        env.observation_space, gym.spaces.Dict) else env
    model = DQN(
        "MlpPolicy", env, learning_rate=hp["lr"], buffer_size=hp["buffer"],
        learning_starts=hp["starts"], batch_size=hp["batch"], gamma=hp["gamma"],
        train_freq=hp["train_freq"], gradient_steps=hp["gradient_steps"],
        # SB3 counts the target period in env steps, ours in gradient updates
        target_update_interval=hp["target_updates"] * hp["train_freq"] // hp["gradient_steps"],
        exploration_initial_eps=hp["eps"], exploration_final_eps=hp["eps"],
        max_grad_norm=10.0, policy_kwargs={"net_arch": list(hp["hidden"])},
        device="cpu", seed=0, verbose=0)
    torch.set_num_threads(threads)  # SB3 may have changed it
    t = time.perf_counter()
    model.learn(total_timesteps=steps)
    wall = time.perf_counter() - t
    env.close()
    return steps / wall, model._n_updates / wall


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--track", default="oval")
    p.add_argument("--steps", type=int, default=20_000, help="env steps per trainer")
    p.add_argument("--num-envs", type=int, default=None, help="ours (default: config default)")
    p.add_argument("--threads", type=int, nargs="+", default=[1], help="torch thread counts")
    p.add_argument("--eps", type=float, default=0.1, help="constant epsilon for both")
    p.add_argument("--no-sb3", action="store_true", help="skip the SB3 run")
    args = p.parse_args(argv)

    from mjdrive.train.config import TrainConfig

    d = TrainConfig()
    num_envs = args.num_envs or d.num_envs
    hp = dict(hidden=d.hidden, lr=d.lr, gamma=d.gamma, batch=d.batch_size,
              buffer=d.buffer_size, starts=min(d.learning_starts, args.steps // 4),
              train_freq=d.train_freq, gradient_steps=d.gradient_steps,
              target_updates=d.target_update_interval, eps=args.eps)
    print(f"machine: {machine()}")
    print(f"track {args.track}; {args.steps} env steps per trainer; hyperparameters {hp}; "
          f"ours num_envs={num_envs}")
    sys.stdout.flush()
    er = env_rate(args.track, 3000)
    print(f"env alone (random actions): {er:8.0f} steps/s  ({1e6 / er:.0f} us/step)")
    for th in args.threads:
        torch.set_num_threads(th)
        ur = update_rate(hp["hidden"], hp["batch"])
        print(f"[threads={th}] learner alone: {ur:8.0f} updates/s ({1e3 / ur:.2f} ms/update, "
              f"MLP {hp['hidden']}, batch {hp['batch']})")
        sys.stdout.flush()
        o_sps, o_ups = ours(args.track, args.steps, hp, num_envs, th)
        print(f"[threads={th}] mjdrive.train: {o_sps:8.0f} env steps/s {o_ups:8.0f} updates/s")
        sys.stdout.flush()
        if args.no_sb3:
            continue
        s_sps, s_ups = sb3(args.track, args.steps, hp, th)
        print(f"[threads={th}] SB3 DQN      : {s_sps:8.0f} env steps/s {s_ups:8.0f} updates/s")
        print(f"[threads={th}] ratio ours/SB3: {o_sps / s_sps:.2f}x env steps/s, "
              f"{o_ups / s_ups:.2f}x updates/s")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
