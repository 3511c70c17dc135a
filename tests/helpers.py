"""Shared test helpers: a kinematic stand-in env for the trainer, fabricated run folders.

``StandInTrack`` mimics the mjdrive contract (Box(10,) float32 state = 8 normalised ranges,
v_norm, psi_err; Discrete(7) in eq. 3 order; the info keys of docs/TASK.md) with a kinematic
car in a gently curving 4 m wide corridor. It lets the trainer be tested without MuJoCo and
is also a fast learning sanity check: a random policy collides after a few metres, a learned
one reaches the goal 60 m away. ``make_run`` writes a run folder with hand-chosen evaluation
results, so the study's per-run numbers can be checked against values worked out by hand.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import gymnasium as gym
import numpy as np

from mjdrive.run_folder import EVAL_COLUMNS, METRICS_COLUMNS

D_MAX = 10.0
WIDTH = 4.0
LENGTH = 60.0
CP_SPACING = 2.0
DT = 0.25
V_MAX = 2.0
# action -> (speed m/s, yaw rate rad/s): straight, brake, straight+left, straight+right,
# turn left in place, turn right in place, reverse
ACTIONS = [(2.0, 0.0), (0.0, 0.0), (2.0, 0.6), (2.0, -0.6), (0.0, 1.2), (0.0, -1.2), (-1.0, 0.0)]


class StandInTrack(gym.Env):
    """Kinematic stand-in for ``mjdrive/Track-v1`` (see module docstring)."""

    metadata = {"render_modes": []}

    def __init__(
        self,
        start: str = "fixed",
        seed: int = 0,
        start_period: int = 1,
        time_limit_steps: int = 200,
    ) -> None:
        self.start = start
        self.start_period = start_period
        self.time_limit_steps = time_limit_steps
        self.observation_space = gym.spaces.Box(-np.pi, np.pi, shape=(10,), dtype=np.float32)
        self.action_space = gym.spaces.Discrete(7)
        self.random = np.random.RandomState(seed)
        self._episodes = 0
        self._start_s = 0.0

    # mjdrive trainer hooks
    def get_rng_state(self):
        return self.random.get_state()

    def set_rng_state(self, state) -> None:
        self.random.set_state(state)

    @staticmethod
    def curvature(s: float) -> float:
        return 0.12 * math.sin(s / 5.0)

    def _obs(self) -> np.ndarray:
        rng = np.empty(8)
        for k in range(8):
            phi = self.h + k * math.pi / 4
            sn = math.sin(phi)
            if sn > 1e-6:
                d = (WIDTH / 2 - self.y) / sn
            elif sn < -1e-6:
                d = (-WIDTH / 2 - self.y) / sn
            else:
                d = D_MAX
            rng[k] = min(max(d, 0.0), D_MAX) / D_MAX
        return np.concatenate([rng, [abs(self.v) / V_MAX, self.h]]).astype(np.float32)

    def _info(self, terms: dict | None = None) -> dict:
        terms = terms or dict.fromkeys(("r_goal", "r_col", "r_cp", "r_rev", "r_time"), 0.0)
        return {
            "arc_length": self.s,
            "start_arc_length": self._start_s,
            "distance": max(self.s_max - self._start_s, 0.0),
            "checkpoint": self.next_cp,
            "checkpoints_passed": self.cps,
            "collision": self.collision,
            "goal": self.goal,
            "diverged": False,
            "sim_time": self.t * DT,
            "speed": abs(self.v),
            **terms,
            "x": self.s,
            "y": self.y,
            "yaw": self.h,
        }

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        if seed is not None:
            self.random = np.random.RandomState(seed)
        if self.start == "dynamic":
            if self._episodes % self.start_period == 0:
                self._start_s = float(self.random.uniform(0.0, LENGTH - 20.0))
        else:
            self._start_s = 0.0
        self._episodes += 1
        self.s = self.s_max = self._start_s
        self.y = float(self.random.uniform(-0.1, 0.1)) if self.start == "dynamic" else 0.0
        self.h, self.v, self.t = 0.0, 0.0, 0
        self.next_cp = int(self.s // CP_SPACING) + 1
        self.cps = 0
        self.collision = self.goal = False
        return self._obs(), self._info()

    def step(self, action):
        v, w = ACTIONS[int(action)]
        self.v = v
        self.s += v * math.cos(self.h) * DT
        self.y += v * math.sin(self.h) * DT
        self.h += (w - self.curvature(self.s) * v) * DT
        self.h = (self.h + math.pi) % (2 * math.pi) - math.pi
        self.t += 1
        terms = {"r_goal": 0.0, "r_col": 0.0, "r_cp": 0.0, "r_rev": 0.0, "r_time": -0.01}
        if v * math.cos(self.h) < 0:
            terms["r_rev"] = -0.1
        while self.s >= self.next_cp * CP_SPACING:
            self.next_cp += 1
            self.cps += 1
            terms["r_cp"] += 1.0
        self.s_max = max(self.s_max, self.s)
        if abs(self.y) > WIDTH / 2:
            self.collision = True
            terms["r_col"] = -20.0
        elif self.s >= LENGTH:
            self.goal = True
            terms["r_goal"] = 20.0
        terminated = self.collision or self.goal
        truncated = not terminated and self.t >= self.time_limit_steps
        return self._obs(), float(sum(terms.values())), terminated, truncated, self._info(terms)


def make_standin(start: str, seed: int) -> StandInTrack:
    """``env_fn`` for :func:`mjdrive.train.dqn.train`."""
    return StandInTrack(start, seed)


def write_csv(path: Path, columns, rows) -> None:
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow(["" if r.get(c) is None else r.get(c) for c in columns])


def make_run(runs: Path, name: str, start: str, seed: int, evals: list[tuple]) -> Path:
    """A run folder with 100 episodes (10 steps each, 1 s each) and evals every 10 episodes.

    ``evals``: (distance, completed, completion_time_min) for episodes 10, 20, ..., 100.
    """
    d = runs / name
    d.mkdir(parents=True)
    (d / "config.json").write_text(
        json.dumps(
            {
                "name": name,
                "start": start,
                "seed": seed,
                "track": "oval",
                "exploration_episodes": 20,
            }
        ),
        encoding="utf-8",
    )
    metrics = []
    for ep in range(1, 101):
        row = dict.fromkeys(METRICS_COLUMNS, 0)
        row.update(
            episode=ep,
            env_steps=10 * ep,
            distance=2.0 if ep <= 20 else 10.0,
            epsilon=1.0,
            wall_time=float(ep),
        )
        metrics.append(row)
    write_csv(d / "metrics.csv", METRICS_COLUMNS, metrics)
    rows = []
    for i, (dist, done, t) in enumerate(evals):
        ep = 10 * (i + 1)
        rows.append(
            {
                "episode": ep,
                "env_steps": 10 * ep,
                "distance": dist,
                "completed": int(done),
                "completion_time_min": t if done else None,
                "return": 0.0,
                "wall_time": float(ep) + 0.5,
            }
        )
    write_csv(d / "eval.csv", EVAL_COLUMNS, rows)
    return d


PLATEAU = [
    (5, 0, None),
    (20, 0, None),
    (50, 0, None),
    (80, 0, None),
    (96, 0, None),
    (97, 0, None),
    (99, 0, None),
    (100, 0, None),
    (100, 0, None),
    (90, 0, None),
]
TRAVERSE = [
    (10, 0, None),
    (30, 0, None),
    (80, 0, None),
    (150, 0, None),
    (170, 0, None),
    (174, 1, 2.0),
    (174, 1, 1.8),
    (50, 0, None),
    (174, 1, 1.5),
    (174, 1, 1.6),
]

#: ``mjdrive-reproduce`` options: the quick preset as small as it goes (one seed, a few
#: seconds of training per run, tiny generalisation caps, few bootstrap resamples).
TINY_QUICK = [
    "--preset",
    "quick",
    "--seeds",
    "1",
    "--max-wall-time",
    "4",
    "--generalization-seconds",
    "5",
    "--generalization-starts",
    "1",
    "--bootstrap-reps",
    "50",
]


#: A tiny trainer config for the stand-in env (``make_standin``): seconds per run, with
#: evaluations and checkpoints every few episodes. Tests add or override what they check.
TINY_TRAIN = dict(
    num_envs=3,
    hidden=(32, 32),
    buffer_size=5000,
    learning_starts=100,
    batch_size=32,
    exploration_episodes=5,
    eps_k_max=40,
    train_freq=2,
    target_update_interval=50,
    eval_every=5,
    checkpoint_every=5,
    progress=False,
    tensorboard=True,
    seed=3,
)


def traversed_from_the_start(monkeypatch) -> None:
    """Runs that count as past their first traversal from episode 0, as if an evaluation
    before the first episode had completed (a resumed run then reads its checkpoint's
    counters): a tiny run never gets round a track, and the options of the fine-tuning phase
    (--start-priority) need one to be seen."""
    from mjdrive.train.runs.session import RunState

    init = RunState.__init__

    def traversed(self, cfg) -> None:
        init(self, cfg)
        self.note_traversal(True, 0)

    monkeypatch.setattr(RunState, "__init__", traversed)
