"""Greedy evaluations during training: the fixed start, ``--eval-starts``, best.pt, videos.

An evaluation drives ``eval_episodes`` greedy episodes from the fixed start and, with
``--eval-starts N``, N more from points along the track, each kind all at once in a vector env
(:func:`~mjdrive.evaluation.evaluate_batch`: one batched forward pass per step): car i of
the starts env is a dynamic start seeded ``seed + EVAL_STARTS + i``, reset with that seed before
every evaluation so that the points are the same each time. :meth:`Evaluator.
evaluate` runs one in the caller's thread (the synchronous loop); :meth:`Evaluator.submit` runs
it in a background thread on a frozen copy of the weights while the actor keeps stepping (the
actor-learner), and :meth:`Evaluator.poll` hands back the finished ones. Either way
:meth:`Evaluator.record` writes the eval.csv row, keeps best.pt (``--best-by``) and its
trajectory, notes the first full traversal and, with ``--start-priority``, hands the
drives' failures to the training envs (:mod:`mjdrive.train.runs.start_priority`).
"""

from __future__ import annotations

import copy
import io
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import torch
from mjdrive.train.actor_learner.affinity import pin_this_thread
from mjdrive.train.actor_learner.envs import (
    EnvFn,
    default_env_fn,
    make_eval_envs,
    make_test_track_envs,
)
from mjdrive.train.config import TrainConfig
from mjdrive.train.runs.checkpoint import save_checkpoint
from mjdrive.train.runs.logger import RunLogger
from mjdrive.train.runs.session import RunState
from mjdrive.train.runs.start_priority import FAILURE_ARCS, StartPriority, failure_arcs

from mjdrive import run_folder, seeds
from mjdrive.evaluation import evaluate_batch, summarize
from mjdrive.run_folder import atomic_write_bytes

__all__ = ["Evaluator", "eval_key"]


def eval_key(s: dict, cfg: TrainConfig) -> tuple:
    """Best-model order (``--best-by``), larger is better.

    'fixed': completed first, then distance (not completed) or lower lap time. 'starts':
    fixed-start completion first, then completions and mean distance over all the
    evaluation's drives, then lap time. When every drive completed, the distances are the
    start-to-goal arcs plus how far each car rolled past its goal, so the lap alone decides.
    On another Gymnasium env (``--env-id``): the mean return.
    """
    if "distance" not in s:  # another Gymnasium env: the mean greedy return
        return (s["return"],)
    time_key = -s["completion_time_min"] if s["completed"] else 0.0
    if cfg.best_by == "starts":
        n = cfg.eval_starts
        done = int(s.get("starts_completed", 0))
        mean = (s["distance"] + n * s.get("starts_distance", 0.0)) / (n + 1)
        if s["completed"] and done == n:
            mean = 0.0  # every drive reached its goal: no distance to compare
        return (int(s["completed"]), done, mean, time_key)
    if s["completed"]:
        return (1, 0.0, time_key)
    return (0, s["distance"], 0.0)


class Evaluator:
    """Greedy evaluations of one run.

    Args:
        cfg: the run's configuration.
        env_fn: ``env_fn(start, seed)``, or ``None`` for the run's mjdrive envs; the
            evaluation vector envs (:func:`~mjdrive.train.actor_learner.envs.make_eval_envs`) are
            ``eval_episodes`` ``fixed`` cars (seed ``cfg.seed + seeds.FIXED_EVAL``) and, with
            ``--eval-starts``, ``eval_starts`` ``dynamic`` ones (seed
            ``cfg.seed + seeds.EVAL_STARTS``).
        run_dir: where best.pt, eval_trajectory_best.npz and videos/ go.
        obs_dim: observation length (saved in best.pt).
        n_actions: number of actions (saved in best.pt).
    """

    def __init__(
        self, cfg: TrainConfig, env_fn: EnvFn, run_dir: Path, obs_dim: int, n_actions: int
    ) -> None:
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.obs_dim, self.n_actions = obs_dim, n_actions
        self.env_fn = env_fn
        on = cfg.eval_every > 0
        self.fixed_seed = cfg.seed + seeds.FIXED_EVAL
        self.starts_seed = cfg.seed + seeds.EVAL_STARTS
        self.envs = (
            make_eval_envs(cfg, "fixed", cfg.eval_episodes, self.fixed_seed, env_fn) if on else None
        )
        self.starts_envs = (
            make_eval_envs(cfg, "dynamic", cfg.eval_starts, self.starts_seed, env_fn)
            if on and cfg.eval_starts > 0
            else None
        )
        self.test_seed = cfg.seed + seeds.TEST_TRACKS_EVAL
        self.test_envs = (
            make_test_track_envs(cfg, cfg.eval_test_tracks, self.test_seed)
            if on and cfg.eval_test_tracks > 0
            else None
        )
        self._video_env = None
        self.n_evals = 0
        self._pool: ThreadPoolExecutor | None = None
        self.thread_cores: frozenset[int] | None = None
        """The CPU cores of the background evaluation thread (``None``: those of the thread
        that starts it)."""
        self._pending: list[tuple[Future, dict]] = []
        self.start_priority: StartPriority | None = None
        """``--start-priority``'s failure window (set by ``build_run``): :meth:`record` adds
        each evaluation's failures to it."""

    def due(self, episode: int) -> bool:
        """Whether an evaluation follows training episode ``episode``."""
        return bool(self.cfg.eval_every) and episode % self.cfg.eval_every == 0

    # --- one evaluation -----------------------------------------------------------------------
    def evaluate(
        self, q_net: torch.nn.Module, device: torch.device | str = "cpu", episode: int = 0
    ) -> tuple[dict, list[dict]]:
        """Drive greedily with ``q_net``; returns ``(summary, fixed-start results)``.

        ``summary`` is :func:`summarize` of the fixed-start drives plus, with
        ``--eval-starts``, ``starts_distance`` and ``starts_completed``, with
        ``--eval-test-tracks``, ``test_distance`` and ``test_completed`` and, with
        ``--start-priority``, the failure arcs of the fixed-start and start drives
        (:data:`FAILURE_ARCS`, which :meth:`record` takes out). A video is recorded
        every ``--video-every`` evaluations (named after ``episode``).
        """
        device = torch.device(device)
        self.n_evals += 1

        def act_batch(o: np.ndarray) -> np.ndarray:
            with torch.inference_mode():
                return q_net(torch.from_numpy(o).to(device)).argmax(dim=1).cpu().numpy()

        results = evaluate_batch(act_batch, self.envs, seed=self.fixed_seed, trajectory=True)
        s, drives = summarize(results), []
        if self.starts_envs is not None:
            drives = evaluate_batch(
                act_batch, self.starts_envs, seed=self.starts_seed, trajectory=False
            )
            s["starts_distance"] = float(np.mean([d["distance"] for d in drives]))
            s["starts_completed"] = int(sum(d["completed"] for d in drives))
        if self.cfg.start_priority > 0:
            s[FAILURE_ARCS] = failure_arcs(results + drives)
        if self.test_envs is not None:  # reported only, never a criterion of best.pt
            test_drives = evaluate_batch(
                act_batch, self.test_envs, seed=self.test_seed, trajectory=False
            )
            s["test_distance"] = float(np.mean([d["distance"] for d in test_drives]))
            s["test_completed"] = int(sum(d["completed"] for d in test_drives))
        if self.cfg.video_every and self.n_evals % self.cfg.video_every == 0:
            self._video(act_batch, episode)
        return s, results

    def _video(self, act_batch, episode: int) -> None:
        from mjdrive.render import record_rollout

        if self._video_env is None:  # a single env: record_rollout drives its dm_env
            self._video_env = (self.env_fn or default_env_fn(self.cfg))("fixed", self.fixed_seed)
        self._video_env.reset(seed=self.fixed_seed)
        (self.run_dir / "videos").mkdir(exist_ok=True)
        record_rollout(
            self._video_env.dm_env,
            lambda ts, _physics: int(act_batch(ts.observation["state"][None])[0]),
            self.run_dir / "videos" / f"eval_ep{episode:07d}.mp4",
            camera="chase",
            frame_skip=self.cfg.video_frame_skip,
        )

    def record(
        self,
        s: dict,
        results: list[dict],
        state: RunState,
        logger: RunLogger,
        q_net_state: dict,
        at: dict | None = None,
        wall: float | None = None,
    ) -> None:
        """Log an evaluation, keep best.pt, note the first traversal (its policy in
        first_traversal.pt), and hand the failures to :attr:`start_priority` (eval.csv's
        ``start_priority_arcs``: the failures the training envs now start before).

        Args:
            s: the summary from :meth:`evaluate`.
            results: its fixed-start results (the best one's trajectory is saved).
            state: the run's state (best eval, first traversal, fine-tune phase).
            logger: the run folder writer.
            q_net_state: the evaluated weights (saved as best.pt when best).
            at: the counters at the evaluation (default: ``state.counters`` now).
            wall: the run's wall time at the evaluation (default: now).
        """
        at = dict(state.counters) if at is None else at
        ep, steps = at["episodes"], at["env_steps"]
        s = dict(s)
        arcs, logged = s.pop(FAILURE_ARCS, None), s
        if self.start_priority is not None and arcs is not None:
            traversed = state.counters["first_traversal_episode"] is not None or s.get("completed")
            n = self.start_priority.record(arcs, traversed=bool(traversed))
            logged = {**s, "start_priority_arcs": n}
        logger.evaluation(logged, ep, steps, state.wall() if wall is None else wall)
        policy = {
            "obs_dim": self.obs_dim,
            "n_actions": self.n_actions,
            "hidden": list(self.cfg.hidden),
            "config": self.cfg.to_dict(),
            "counters": at,
            "eval": {**s, "episode": ep, "env_steps": steps},
            "q_net": q_net_state,
        }
        if s.get("completed") and state.counters["first_traversal_episode"] is None:
            save_checkpoint(self.run_dir / run_folder.FIRST_TRAVERSAL, policy)
        if state.best is None or eval_key(s, self.cfg) > eval_key(state.best, self.cfg):
            state.best = policy["eval"]
            key = "distance" if "distance" in results[0] else "return"
            top = max(results, key=lambda r: r[key])
            save_checkpoint(self.run_dir / run_folder.BEST, policy)
            if "x" in top:  # an mjdrive drive's trajectory
                buf = io.BytesIO()
                np.savez(buf, x=top["x"], y=top["y"], arc_length=top["arc_length"])
                atomic_write_bytes(self.run_dir / "eval_trajectory_best.npz", buf.getvalue())
        state.note_traversal(bool(s.get("completed", False)), ep)

    # --- in the background (actor-learner) ----------------------------------------------------
    def submit(self, q_net: torch.nn.Module, at: dict, wall: float) -> None:
        """Start an evaluation of a frozen CPU copy of ``q_net`` in a background thread.

        Args:
            q_net: the weights to evaluate (copied now; training goes on).
            at: the counters at this moment (the eval.csv row's episode and env step).
            wall: the run's wall time at this moment.
        """
        if self._pool is None:
            self._pool = ThreadPoolExecutor(
                1,
                thread_name_prefix="mjdrive-eval",
                initializer=pin_this_thread,
                initargs=(self.thread_cores,),
            )
        frozen = copy.deepcopy(q_net).cpu().eval()
        fut = self._pool.submit(self.evaluate, frozen, "cpu", at["episodes"])
        self._pending.append((fut, {"at": dict(at), "wall": wall, "q": frozen.state_dict()}))

    @property
    def pending(self) -> int:
        """Submitted evaluations not handed back by :meth:`poll` yet."""
        return len(self._pending)

    def poll(self, state: RunState, logger: RunLogger, wait: bool = False) -> int:
        """Record the finished background evaluations in submission order.

        Args:
            state: see :meth:`record`.
            logger: see :meth:`record`.
            wait: block until every submitted evaluation has finished.

        Returns:
            How many were recorded. An evaluation's exception is raised here.
        """
        done = 0
        while self._pending and (wait or self._pending[0][0].done()):
            fut, meta = self._pending.pop(0)
            s, results = fut.result()
            self.record(s, results, state, logger, meta["q"], at=meta["at"], wall=meta["wall"])
            done += 1
        return done

    def close(self) -> None:
        """Stop the background thread and close the evaluation envs."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
        for env in (self.envs, self.starts_envs, self.test_envs, self._video_env):
            if env is not None and hasattr(env, "close"):
                env.close()
