"""DQN on the mjdrive track: the training loop and the ``mjdrive-train`` CLI.

Reads top to bottom like CleanRL's ``dqn.py``: seed, envs, epsilon-greedy (eq. 9), replay add
(1- or n-step), update (Huber or MSE loss on the eq. 1 target, plain or Double DQN), target sync,
greedy evaluation from the fixed start, save. Several in-process envs are stepped in lockstep
so that one batched forward pass picks all greedy actions; gradient steps are counted per env
step.

Exit codes of ``mjdrive-train``: 0 finished (a stop criterion was met), 130 interrupted by
SIGINT or SIGTERM after a final checkpoint was written (resume with ``--resume``), 2 bad
configuration or unusable checkpoint.
"""

from __future__ import annotations

import io
import math
import random
import signal
import sys
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from mjdrive import seeds
from mjdrive.run_folder import (
    EVAL_COLUMNS,
    EVAL_STARTS_COLUMNS,
    METRICS_COLUMNS,
    REWARD_TERMS,
    CsvWriter,
    atomic_write_bytes,
    truncate_csv,
    write_json,
)

from .checkpoint import (
    CheckpointError,
    check_compatible,
    load_checkpoint,
    rng_state,
    save_checkpoint,
    set_rng_state,
)
from .config import TrainConfig, parse_args
from .evaluate import evaluate_policy, make_env, resolve_device, summarize
from .n_step import NStepAccumulator
from .q_network import QNetwork, sync_target, td_target
from .replay_buffer import ReplayBuffer
from .schedules import EpsilonSchedule, linear_lr

__all__ = ["train", "main"]


EnvFn = Callable[[str, int], Any]
"""``env_fn(start, seed) -> env`` with ``reset() -> (obs, info)`` and
``step(a) -> (obs, reward, terminated, truncated, info)``, ``observation_space``,
``action_space`` and optionally ``get_rng_state`` / ``set_rng_state`` / ``close``."""


class _Stop:
    """SIGINT / SIGTERM -> a flag checked by the loop (final checkpoint, then exit 130)."""

    def __init__(self) -> None:
        self.signum: int | None = None
        self._old: dict = {}

    def __enter__(self) -> _Stop:
        for s in (signal.SIGINT, signal.SIGTERM):
            try:
                self._old[s] = signal.signal(s, self._handle)
            except ValueError:  # not the main thread: no handlers
                pass
        return self

    def _handle(self, signum, frame) -> None:
        self.signum = signum

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)


# --- the trainer ------------------------------------------------------------------------------
def train(cfg: TrainConfig, *, resume: bool = False, env_fn: EnvFn | None = None) -> dict:
    """Train a DQN as configured; write the run folder ``cfg.run_dir()``.

    Args:
        cfg: the configuration (validated here).
        resume: continue from ``<run_dir>/checkpoint.pt`` instead of starting fresh.
        env_fn: ``env_fn(start, seed) -> env`` override (tests, other envs); the default
            builds mjdrive envs on ``cfg.track`` with ``cfg.task_kwargs`` and
            ``cfg.environment_kwargs``. Evaluation envs are made with ``start="fixed"``.

    Returns:
        Summary dict: ``episodes, env_steps, updates, best_eval, first_traversal_episode,
        interrupted (signal number or None), stop_reason, run_dir``.

    Raises:
        ValueError: bad config; the run folder already holds a run and ``resume`` is False.
        CheckpointError: the checkpoint to resume is corrupt or does not match.
    """
    cfg.validate()
    run_dir = Path(cfg.run_dir())
    ckpt_path = run_dir / "checkpoint.pt"
    if resume and not ckpt_path.is_file():
        raise CheckpointError(f"cannot resume: {ckpt_path} does not exist; start a fresh run "
                              "(drop --resume) or pass the right run folder")
    if not resume and ckpt_path.exists():
        raise ValueError(f"run folder {run_dir} already holds a run (checkpoint.pt); continue "
                         f"it with --resume {run_dir} or choose another --name")
    device = resolve_device(cfg.device)
    if device.type == "cpu" and cfg.torch_threads > 0:
        torch.set_num_threads(cfg.torch_threads)

    # seeding ---------------------------------------------------------------------------
    random.seed(cfg.seed)
    np.random.seed(cfg.seed % 2**32)
    torch.manual_seed(cfg.seed)
    explore_rng = np.random.default_rng(cfg.seed)

    # envs ------------------------------------------------------------------------------
    if env_fn is None:
        def env_fn(start: str, seed: int):
            return make_env(cfg.track, start, cfg.task_kwargs, cfg.environment_kwargs, seed)
    n_envs = cfg.num_envs
    envs = [env_fn(cfg.start, cfg.seed + i) for i in range(n_envs)]
    eval_env = env_fn("fixed", cfg.seed + seeds.FIXED_EVAL) if cfg.eval_every > 0 else None
    # --eval-starts: dynamic-start draws, rewound before every evaluation to the same points
    starts_env = (env_fn("dynamic", cfg.seed + seeds.EVAL_STARTS)
                  if cfg.eval_every > 0 and cfg.eval_starts > 0 else None)
    starts_rng0 = (starts_env.get_rng_state()
                   if starts_env is not None and hasattr(starts_env, "get_rng_state") else None)
    obs_dim = int(np.prod(envs[0].observation_space.shape))
    n_actions = int(envs[0].action_space.n)

    # learner ---------------------------------------------------------------------------
    q_net = QNetwork(obs_dim, n_actions, cfg.hidden).to(device)
    q_net_target = QNetwork(obs_dim, n_actions, cfg.hidden).to(device)
    if cfg.init_from and not resume:
        _load_weights(q_net, cfg.init_from, obs_dim=obs_dim, n_actions=n_actions,
                      hidden=cfg.hidden)
    q_net_target.load_state_dict(q_net.state_dict())
    q_net_target.requires_grad_(False)
    try:
        optimizer = torch.optim.Adam(q_net.parameters(), lr=cfg.lr, fused=True)
    except (RuntimeError, TypeError, ValueError):  # no fused kernel for this device
        optimizer = torch.optim.Adam(q_net.parameters(), lr=cfg.lr)
    buffer = ReplayBuffer(cfg.buffer_size, obs_dim, seed=cfg.seed + 1)
    sched = EpsilonSchedule(cfg.exploration_episodes, cfg.eps_k_max, cfg.eps_power,
                            cfg.eps_start, cfg.eps_min,
                            cfg.fine_tune_eps if cfg.fine_tune_eps >= 0 else None)

    counters = {"episodes": 0, "env_steps": 0, "updates": 0, "wall_time": 0.0,
                "first_traversal_episode": None, "fine_tune_from": None}
    best: dict | None = None  # best eval summary (+ "episode")

    # resume ----------------------------------------------------------------------------
    if resume:
        ckpt = load_checkpoint(ckpt_path)
        check_compatible(ckpt_path, ckpt, obs_dim=obs_dim, n_actions=n_actions,
                         hidden=cfg.hidden)
        try:
            q_net.load_state_dict(ckpt["q_net"])
            q_net_target.load_state_dict(ckpt["q_net_target"])
            optimizer.load_state_dict(ckpt["optimizer"])
        except (RuntimeError, KeyError, ValueError) as exc:
            raise CheckpointError(f"checkpoint {ckpt_path} does not fit this run's networks "
                                  f"({exc}); resume with the settings it was trained with, or "
                                  "start a fresh run") from exc
        counters.update(ckpt["counters"])
        best = ckpt.get("best")
        set_rng_state(ckpt["rng"])
        explore_rng.bit_generator.state = ckpt["explore_rng"]
        if "buffer" in ckpt:
            buffer.load_state_dict(ckpt["buffer"])
        else:
            buffer.rng.bit_generator.state = ckpt["buffer_rng"]
        for env, st in zip(envs + [eval_env], ckpt.get("env_rng", []), strict=False):
            if env is not None and st is not None and hasattr(env, "set_rng_state"):
                env.set_rng_state(st)
        sched.fine_tune_from = counters["fine_tune_from"]
        truncate_csv(run_dir / "metrics.csv", counters["episodes"])
        truncate_csv(run_dir / "eval.csv", counters["episodes"])
    run_dir.mkdir(parents=True, exist_ok=True)
    # the CSVs first: a resume they refuse (changed columns) must not rewrite config.json
    metrics_csv = CsvWriter(run_dir / "metrics.csv", METRICS_COLUMNS)
    eval_csv = CsvWriter(run_dir / "eval.csv",
                    EVAL_COLUMNS + (EVAL_STARTS_COLUMNS if starts_env is not None else []))
    write_json(run_dir / "config.json", cfg.to_dict())
    tb = None
    if cfg.tensorboard:
        from torch.utils.tensorboard import SummaryWriter

        # purge_step drops events written after the checkpoint we resume from
        tb = SummaryWriter(str(run_dir / "tb"),
                           purge_step=counters["env_steps"] if resume else None)

    # helpers (closures over the state above) -------------------------------------------
    loss_sum = torch.zeros((), device=device)
    q_sum = torch.zeros((), device=device)
    n_logged = 0

    td_loss = F.smooth_l1_loss if cfg.loss == "huber" else F.mse_loss  # chosen once

    def update() -> None:
        nonlocal loss_sum, q_sum, n_logged
        if cfg.lr_decay_steps:
            lr = linear_lr(counters["env_steps"], lr=cfg.lr, lr_final=cfg.lr_final,
                           start=cfg.lr_decay_start, steps=cfg.lr_decay_steps)
            for group in optimizer.param_groups:
                group["lr"] = lr
        b = buffer.sample(cfg.batch_size)
        obs_t = torch.from_numpy(b["obs"]).to(device, non_blocking=True)
        act_t = torch.from_numpy(b["actions"]).to(device, non_blocking=True)
        rew_t = torch.from_numpy(b["rewards"]).to(device, non_blocking=True)
        nobs_t = torch.from_numpy(b["next_obs"]).to(device, non_blocking=True)
        done_t = torch.from_numpy(b["dones"]).to(device, non_blocking=True)
        y = td_target(q_net, q_net_target, rew_t, nobs_t, done_t, cfg.gamma**cfg.n_step,
                      cfg.double_dqn)
        q = q_net(obs_t).gather(1, act_t.unsqueeze(1)).squeeze(1)
        loss = td_loss(q, y)
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        if cfg.max_grad_norm > 0:
            torch.nn.utils.clip_grad_norm_(q_net.parameters(), cfg.max_grad_norm)
        optimizer.step()
        counters["updates"] += 1
        if counters["updates"] % cfg.target_update_interval == 0:
            sync_target(q_net, q_net_target, cfg.tau)
        loss_sum += loss.detach()
        q_sum += q.detach().mean()
        n_logged += 1

    def greedy(obs_batch: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            x = torch.from_numpy(obs_batch).to(device)
            return q_net(x).argmax(dim=1).cpu().numpy()

    def save(path: Path) -> None:
        payload = {
            "obs_dim": obs_dim, "n_actions": n_actions, "hidden": list(cfg.hidden),
            "config": cfg.to_dict(), "counters": dict(counters), "best": best,
            "q_net": q_net.state_dict(), "q_net_target": q_net_target.state_dict(),
            "optimizer": optimizer.state_dict(), "rng": rng_state(),
            "explore_rng": explore_rng.bit_generator.state,
            "buffer_rng": buffer.rng.bit_generator.state,
            "env_rng": [e.get_rng_state() if e is not None and hasattr(e, "get_rng_state")
                        else None for e in envs + [eval_env]],
        }
        if cfg.save_buffer:
            payload["buffer"] = buffer.state_dict()
        save_checkpoint(path, payload)

    t_start = time.perf_counter()
    wall0 = counters["wall_time"]

    def wall() -> float:
        return wall0 + time.perf_counter() - t_start

    n_evals = 0

    def run_eval() -> None:
        nonlocal best, n_evals
        n_evals += 1
        policy = lambda o: int(greedy(o[None])[0])  # noqa: E731
        results = evaluate_policy(policy, env=eval_env, episodes=cfg.eval_episodes,
                                  trajectory=True)
        s = summarize(results)
        if starts_env is not None:
            if starts_rng0 is not None:
                starts_env.set_rng_state(starts_rng0)
            drives = evaluate_policy(policy, env=starts_env, episodes=cfg.eval_starts,
                                     trajectory=False)
            s["starts_distance"] = float(np.mean([d["distance"] for d in drives]))
            s["starts_completed"] = int(sum(d["completed"] for d in drives))
            if tb is not None:
                tb.add_scalar("eval/starts_distance", s["starts_distance"], counters["env_steps"])
                tb.add_scalar("eval/starts_completed", s["starts_completed"],
                              counters["env_steps"])
        ep, steps = counters["episodes"], counters["env_steps"]
        eval_csv.write({"episode": ep, "env_steps": steps, **s, "wall_time": wall()})
        if tb is not None:
            tb.add_scalar("eval/distance", s["distance"], steps)
            tb.add_scalar("eval/completed", float(s["completed"]), steps)
            tb.add_scalar("eval/return", s["return"], steps)
            if s["completed"]:
                tb.add_scalar("eval/completion_time_min", s["completion_time_min"], steps)
        if best is None or _eval_key(s, cfg) > _eval_key(best, cfg):
            best = {**s, "episode": ep, "env_steps": steps}
            top = max(results, key=lambda r: r["distance"])
            save_checkpoint(run_dir / "best.pt", {
                "obs_dim": obs_dim, "n_actions": n_actions, "hidden": list(cfg.hidden),
                "config": cfg.to_dict(), "counters": dict(counters), "eval": best,
                "q_net": q_net.state_dict()})
            buf = io.BytesIO()
            np.savez(buf, x=top["x"], y=top["y"], arc_length=top["arc_length"])
            atomic_write_bytes(run_dir / "eval_trajectory_best.npz", buf.getvalue())
        if cfg.video_every and n_evals % cfg.video_every == 0:
            from mjdrive.render import record_rollout

            (run_dir / "videos").mkdir(exist_ok=True)
            record_rollout(eval_env.dm_env,
                           lambda ts, _physics: int(greedy(ts.observation["state"][None])[0]),
                           run_dir / "videos" / f"eval_ep{ep:07d}.mp4", camera="chase",
                           frame_skip=cfg.video_frame_skip)
        if s["completed"] and counters["first_traversal_episode"] is None:
            counters["first_traversal_episode"] = ep
            if sched.fine_tune_eps is not None:
                counters["fine_tune_from"] = sched.fine_tune_from = ep + 1

    # progress ---------------------------------------------------------------------------
    from tqdm.auto import tqdm

    bar = tqdm(total=cfg.max_episodes or None, initial=counters["episodes"], unit="ep",
               disable=not cfg.progress, dynamic_ncols=True, desc=run_dir.name)
    recent = deque(maxlen=100)
    last_bar, steps_at_bar, t_bar = 0.0, counters["env_steps"], time.perf_counter()

    # rollout state ----------------------------------------------------------------------
    obs = np.zeros((n_envs, obs_dim), dtype=np.float32)
    ep_ret = np.zeros(n_envs)
    ep_terms = np.zeros((n_envs, len(REWARD_TERMS)))
    ep_len = np.zeros(n_envs, dtype=np.int64)
    ep_eps = np.zeros(n_envs)
    for i, env in enumerate(envs):
        obs[i] = env.reset()[0]
    n_step = NStepAccumulator(n_envs, cfg.n_step, cfg.gamma) if cfg.n_step > 1 else None
    pending = 0  # env steps since the last training round
    stop_reason = None

    def eps_now() -> float:
        k = (counters["episodes"] if cfg.eps_unit == "episode" else counters["env_steps"]) + 1
        return sched(k)

    ep_eps[:] = eps_now()
    with _Stop() as stop:
        while stop_reason is None:
            # act: epsilon-greedy, one forward pass for all envs that exploit
            actions = explore_rng.integers(0, n_actions, size=n_envs)
            exploit = explore_rng.random(n_envs) >= ep_eps
            if exploit.any():
                actions[exploit] = greedy(obs)[exploit]
            next_obs = np.empty_like(obs)
            rewards = np.empty(n_envs, dtype=np.float32)
            terminated = np.zeros(n_envs, dtype=bool)
            truncated = np.zeros(n_envs, dtype=bool)
            finished = []
            for i, env in enumerate(envs):
                o, r, term, trunc, info = env.step(int(actions[i]))
                next_obs[i], rewards[i], terminated[i], truncated[i] = o, r, term, trunc
                ep_ret[i] += r
                ep_len[i] += 1
                for j, name in enumerate(REWARD_TERMS):
                    ep_terms[i, j] += info.get(name, 0.0)
                if term or trunc:
                    finished.append((i, info))
            learn_rewards = rewards * cfg.reward_scale if cfg.reward_scale != 1.0 else rewards
            if n_step is None:
                buffer.add(obs, actions, learn_rewards, next_obs, terminated)
            else:
                ready = [t for i in range(n_envs) for t in n_step.push(
                    i, obs[i], actions[i], learn_rewards[i], next_obs[i], terminated[i],
                    truncated[i])]
                if ready:
                    buffer.add(*(np.array(col) for col in zip(*ready, strict=True)))
            obs = next_obs
            counters["env_steps"] += n_envs

            # learn: gradient_steps every train_freq env steps
            if (counters["env_steps"] >= cfg.learning_starts and len(buffer) >= cfg.batch_size
                    and len(buffer) >= min(cfg.learning_starts, cfg.buffer_size)):
                pending += n_envs
                rounds, pending = divmod(pending, cfg.train_freq)
                for _ in range(rounds * cfg.gradient_steps):
                    update()

            # episode ends: log, evaluate, checkpoint, stop checks
            for i, info in finished:
                if stop_reason is not None:
                    break
                counters["episodes"] += 1
                ep, steps = counters["episodes"], counters["env_steps"]
                row = {
                    "episode": ep, "env_steps": steps,
                    "start_arc_length": float(info.get("start_arc_length", math.nan)),
                    "distance": float(info.get("distance", math.nan)),
                    "checkpoints": int(info.get("checkpoints_passed", 0)),
                    "collision": bool(info.get("collision", False)),
                    "goal": bool(info.get("goal", False)),
                    "return": float(ep_ret[i]),
                    **{n: float(ep_terms[i, j]) for j, n in enumerate(REWARD_TERMS)},
                    "sim_time": float(info.get("sim_time", math.nan)),
                    "epsilon": float(ep_eps[i]), "wall_time": wall(),
                }
                metrics_csv.write(row)
                recent.append(row["distance"])
                if tb is not None:
                    tb.add_scalar("rollout/ep_distance", row["distance"], steps)
                    tb.add_scalar("rollout/ep_return", row["return"], steps)
                    tb.add_scalar("rollout/ep_len", float(ep_len[i]), steps)
                    tb.add_scalar("rollout/start_arc_length", row["start_arc_length"], steps)
                    tb.add_scalar("rollout/exploration_rate", row["epsilon"], steps)
                    if n_logged:
                        tb.add_scalar("train/loss", (loss_sum / n_logged).item(), steps)
                        tb.add_scalar("train/q_mean", (q_sum / n_logged).item(), steps)
                        tb.add_scalar("train/n_updates", counters["updates"], steps)
                        tb.add_scalar("train/learning_rate",
                                      optimizer.param_groups[0]["lr"], steps)
                if n_logged:
                    loss_sum.zero_()
                    q_sum.zero_()
                    n_logged = 0
                obs[i] = envs[i].reset()[0]
                ep_ret[i] = 0.0
                ep_terms[i] = 0.0
                ep_len[i] = 0
                bar.update(1)

                if cfg.eval_every and ep % cfg.eval_every == 0:
                    run_eval()
                stop_reason = _stop_reason(cfg, counters, wall() - wall0)
                if ep % cfg.checkpoint_every == 0 and stop_reason is None:
                    counters["wall_time"] = wall()
                    save(ckpt_path)
                ep_eps[i] = eps_now()  # the epsilon of the episode this env starts now
            if stop_reason is None:
                stop_reason = _stop_reason(cfg, counters, wall() - wall0)
            if stop_reason is None and stop.signum is not None:
                stop_reason = f"signal {signal.Signals(stop.signum).name}"

            now = time.perf_counter()
            if now - last_bar > 0.5 and not bar.disable:
                sps = (counters["env_steps"] - steps_at_bar) / max(now - t_bar, 1e-9)
                bar.set_postfix(eps=f"{eps_now():.3f}",
                                dist=f"{np.mean(recent) if recent else 0.0:.1f}",
                                best=f"{best['distance']:.1f}" if best else "-",
                                sps=f"{sps:.0f}", refresh=False)
                last_bar, steps_at_bar, t_bar = now, counters["env_steps"], now

        counters["wall_time"] = wall()
        save(ckpt_path)
    bar.close()
    metrics_csv.close()
    eval_csv.close()
    if tb is not None:
        tb.flush()
        tb.close()
    for env in envs + [eval_env, starts_env]:
        if env is not None and hasattr(env, "close"):
            env.close()
    return {
        "episodes": counters["episodes"], "env_steps": counters["env_steps"],
        "updates": counters["updates"], "best_eval": best,
        "first_traversal_episode": counters["first_traversal_episode"],
        "interrupted": stop.signum, "stop_reason": stop_reason, "run_dir": str(run_dir),
        "wall_time_this_process": time.perf_counter() - t_start,
    }


def _load_weights(q_net: torch.nn.Module, path: str, **dims) -> None:
    """Copy the Q-network weights of a best.pt / checkpoint.pt into ``q_net`` (--init-from)."""
    ckpt = load_checkpoint(path)
    check_compatible(path, ckpt, **dims)
    if "q_net" not in ckpt:
        raise CheckpointError(f"--init-from {path}: the file holds no 'q_net' weights; pass a "
                              "best.pt or checkpoint.pt written by mjdrive-train")
    try:
        q_net.load_state_dict(ckpt["q_net"])
    except (RuntimeError, KeyError, ValueError) as exc:
        raise CheckpointError(f"--init-from {path}: the weights do not fit this network "
                              f"({exc}); use the --hidden it was trained with") from exc


def _eval_key(s: dict, cfg: TrainConfig) -> tuple:
    """Best-model order (--best-by). 'fixed': completed first, then distance (not completed)
    or lower lap time. 'starts': fixed-start completion first, then completions and mean
    distance over all the evaluation's drives, then lap time."""
    time_key = -s["completion_time_min"] if s["completed"] else 0.0
    if cfg.best_by == "starts":
        n = cfg.eval_starts
        mean = (s["distance"] + n * s.get("starts_distance", 0.0)) / (n + 1)
        return (int(s["completed"]), s.get("starts_completed", 0), mean, time_key)
    if s["completed"]:
        return (1, 0.0, time_key)
    return (0, s["distance"], 0.0)


def _stop_reason(cfg: TrainConfig, c: dict, elapsed: float) -> str | None:
    if cfg.max_episodes and c["episodes"] >= cfg.max_episodes:
        return "max_episodes"
    if cfg.max_env_steps and c["env_steps"] >= cfg.max_env_steps:
        return "max_env_steps"
    if cfg.max_wall_time and elapsed >= cfg.max_wall_time:
        return "max_wall_time"
    ft = c["first_traversal_episode"]
    if (cfg.fine_tune_episodes >= 0 and ft is not None
            and c["episodes"] >= ft + cfg.fine_tune_episodes):
        return "fine_tune_episodes"
    return None


def main(argv: list[str] | None = None) -> int:
    """``mjdrive-train``: parse the CLI, train, return the exit code (0, 130 or 2)."""
    try:
        cfg, resume, _ = parse_args(argv)
        result = train(cfg, resume=resume is not None)
    except (ValueError, CheckpointError) as exc:
        print(f"mjdrive-train: error: {exc}", file=sys.stderr)
        return 2
    best = result["best_eval"]
    print(f"run {result['run_dir']}: stopped ({result['stop_reason']}) after "
          f"{result['episodes']} episodes, {result['env_steps']} env steps, "
          f"{result['updates']} updates; best eval "
          + (f"{best['distance']:.1f} m (episode {best['episode']}"
             + (f", traversal in {best['completion_time_min']:.2f} min)" if best["completed"]
                else ")") if best else "none"))
    if result["interrupted"] is not None:
        print(f"interrupted; resume with: mjdrive-train --resume {result['run_dir']}")
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
