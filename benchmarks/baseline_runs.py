"""One row of the baselines: train one agent on one track for one seed into its folder,
resumably, then score its final policy with ``mjdrive.benchmark.score`` (``mjdrive-score``).

A row's folder (``OUT/<track>/<agent>-s<seed>/``)::

    row.json         what the row is: agent, env id, track, seed, budget, hyperparameters
    checkpoint.zip   SB3 rows: the model, its replay buffer and the counters, one atomic file
    episodes.csv     SB3 rows: one line per training episode
    final.zip        SB3 rows: the model at the end of the budget (what is scored)
    config.json ...  mjdrive-dqn rows: the folder is an mjdrive-train run folder
                     (checkpoint.pt holds the final weights, best.pt the trainer's pick)
    train.json       the finished training: env steps, wall clock, machine, code, sessions
    score.json       the mjdrive-score JSON of the final policy
    score-best.json  mjdrive-dqn rows: the same of best.pt

Running a row again continues it: an SB3 row loads ``checkpoint.zip`` (written every
``checkpoint_seconds`` of wall clock, at the start of a rollout, and when the run stops;
``benchmarks/baseline_sb3.py``), the mjdrive-dqn row resumes with ``mjdrive-train
--resume``; a trained row is only scored, a scored one skipped. As with ``mjdrive-train
--resume``, the episodes in progress at the checkpoint are abandoned and the envs and RNGs
reseeded (from the seed and the env steps), so a resumed row is not bit for bit the row that
was never stopped.
"""

from __future__ import annotations

import json
import math
import shlex
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from benchmarks.baseline_agents import Agent
from benchmarks.baseline_sb3 import FINAL, train_sb3
from benchmarks.pairs import machine_facts
from mjdrive.provenance import code_info, now
from mjdrive.run_folder import remove_stale_temp_files, write_json

__all__ = ["Row", "run_row", "row_status", "EXIT_INTERRUPTED"]

EXIT_INTERRUPTED = 130
ROW, TRAIN, SCORE, SCORE_BEST = "row.json", "train.json", "score.json", "score-best.json"


@dataclass(frozen=True)
class Row:
    """One row: ``agent`` on ``track`` for ``seed``, ``steps`` env steps, scored on
    ``score_episodes`` + ``score_episodes`` drives."""

    agent: Agent
    track: str
    seed: int
    steps: int
    score_episodes: int = 20

    @property
    def name(self) -> str:
        return f"{self.agent.name}-s{self.seed}"

    def folder(self, out: str | Path) -> Path:
        return Path(out) / self.track / self.name

    def spec(self) -> dict:
        """What the row is; a rerun into the same folder must have the same."""
        a = self.agent
        return {
            "agent": a.name,
            "algorithm": a.algorithm,
            "env_id": a.env_id,
            "track": self.track,
            "seed": self.seed,
            "steps": self.steps,
            "n_envs": a.n_envs,
            "hyperparameters": a.hyperparameters,
            "hyperparameters_source": a.source,
            "score_episodes": self.score_episodes,
        }

    def command(self, out: str | Path | None = None) -> str:
        """The one command that makes this row."""
        argv = [
            "python",
            "benchmarks/baselines.py",
            "run",
            self.agent.name,
            "--track",
            self.track,
            "--seed",
            str(self.seed),
            "--steps",
            str(self.steps),
        ]
        if self.score_episodes != 20:
            argv += ["--score-episodes", str(self.score_episodes)]
        if out is not None:
            argv += ["--out", str(out)]
        return shlex.join(argv)


def _read_json(path: Path) -> dict | None:
    """A JSON file's dict, or None when it is missing or unreadable (a row redoes that step)."""
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def row_status(row: Row, out: str | Path) -> str:
    """``scored``, ``trained``, ``started`` or ``new``."""
    folder = row.folder(out)
    # an mjdrive-dqn row's best.pt too, if its run evaluated at all (every 50 episodes)
    best = not row.agent.is_sb3 and (folder / "best.pt").is_file()
    scores = [SCORE, SCORE_BEST] if best else [SCORE]
    if all(_read_json(folder / s) is not None for s in scores):
        return "scored"
    if (_read_json(folder / TRAIN) or {}).get("finished"):
        return "trained"
    return "started" if (folder / ROW).is_file() else "new"


def _check_spec(row: Row, folder: Path) -> None:
    """Write row.json, or check that the folder holds this very row."""
    old = _read_json(folder / ROW)
    if old is None:
        write_json(folder / ROW, {**row.spec(), "command": row.command()})
        return
    new = row.spec()
    diff = [k for k in new if old.get(k) != new[k]]
    if diff:
        k = diff[0]
        raise ValueError(
            f"{folder} holds another row ({k}: {old.get(k)!r} there, {new[k]!r} here); "
            f"rerun it with the same options, or give another --out (or delete {folder} to "
            "start that row over)"
        )


# ----------------------------------------------------------------------------- mjdrive-dqn
def _train_mjdrive(row: Row, folder: Path, device: str, every_s: float):
    """Train (or resume) the reference DQN with ``mjdrive-train``; returns ``(finished,
    state)``."""
    from mjdrive.train.dqn import main as train_main
    from mjdrive.train.runs.checkpoint import load_checkpoint

    argv = [
        "--track",
        row.track,
        "--start",
        "dynamic",
        "--seed",
        str(row.seed),
        "--max-episodes",
        "0",
        "--max-env-steps",
        str(row.steps),
        "--device",
        device,
        "--checkpoint-every-seconds",
        str(every_s),
        "--no-progress",
        "--runs-dir",
        str(folder.parent),
        "--name",
        folder.name,
    ]
    from_steps = 0
    if (folder / "checkpoint.pt").is_file():
        argv += ["--resume", str(folder)]
        from_steps = int(load_checkpoint(folder / "checkpoint.pt")["counters"]["env_steps"])
    rc = train_main(argv)
    if rc not in (0, EXIT_INTERRUPTED):
        raise ValueError(
            f"mjdrive-train {shlex.join(argv)} failed with exit code {rc} (its message is above)"
        )
    counters = load_checkpoint(folder / "checkpoint.pt")["counters"]
    state = {
        "env_steps": int(counters["env_steps"]),
        "wall_time_s": float(counters["wall_time"]),
        "episodes": int(counters["episodes"]),
        "from_env_steps": from_steps,
        "mjdrive_train": ["mjdrive-train", *argv],
    }
    return rc == 0, state


# ----------------------------------------------------------------------------- the row
def _score(row: Row, policy_path: Path, label: str) -> dict:
    from mjdrive.benchmark import score
    from mjdrive.evaluation import load_policy

    policy = load_policy(str(policy_path), "cpu")
    t0 = time.monotonic()
    result = score(
        policy, row.track, episodes=row.score_episodes, continuous=row.agent.continuous, label=label
    )
    result["scoring_wall_time_s"] = time.monotonic() - t0
    result["policy_file"] = policy_path.name
    return result


def run_row(
    row: Row,
    out: str | Path,
    *,
    device: str = "cpu",
    checkpoint_seconds: float = 120.0,
    threads: int | None = None,
) -> int:
    """Train and score ``row`` under ``out``, continuing whatever the folder holds.

    Returns:
        0 when the row is scored, :data:`EXIT_INTERRUPTED` (130) when a signal stopped it
        (a checkpoint was written: run it again to continue).

    Raises:
        ValueError: the folder holds another row, or an unreadable checkpoint.
    """
    folder = row.folder(out)
    folder.mkdir(parents=True, exist_ok=True)
    _check_spec(row, folder)
    if row_status(row, out) == "scored":
        print(f"[baselines] {row.name} on {row.track}: already scored ({folder}); skipped")
        return 0
    remove_stale_temp_files(folder)
    if row_status(row, out) != "trained":
        t0, cpu0 = now(), time.process_time()
        if row.agent.is_sb3:
            finished, state = train_sb3(row, folder, device, checkpoint_seconds, threads)
        else:
            finished, state = _train_mjdrive(row, folder, device, checkpoint_seconds)
        if not finished:
            print(
                f"[baselines] {row.name} on {row.track}: interrupted at {state['env_steps']} "
                f"env steps (checkpoint written); run the same command to continue"
            )
            return EXIT_INTERRUPTED
        # this session's CPU time per env step: the cost of the row on an idle machine
        start_steps = state.pop("from_env_steps")
        last = {
            "started": t0,
            "from_env_steps": start_steps,
            "env_steps": state["env_steps"] - start_steps,
            "cpu_time_s": time.process_time() - cpu0,
        }
        write_json(
            folder / TRAIN,
            {
                "finished": True,
                "finished_at": now(),
                "device": device,
                "machine": machine_facts(),
                "code": code_info(),
                "command": row.command(),
                **state,
                "last_session": last,
            },
        )
    policies = (
        {SCORE: folder / FINAL}
        if row.agent.is_sb3
        else {SCORE: folder / "checkpoint.pt", SCORE_BEST: folder / "best.pt"}
    )
    for name, path in policies.items():
        if name == SCORE_BEST and not path.is_file():
            print(f"[baselines] {row.name} on {row.track}: no best.pt (no evaluation ran)")
            continue
        if _read_json(folder / name) is None:
            label = row.name + ("" if name == SCORE else " best.pt")
            result = _score(row, path, label)
            write_json(folder / name, _finite(result))
            print(
                f"[baselines] {label} on {row.track}: score {result['score']:.3f}, "
                f"completed {result['completion_rate']:.0%} ({folder / name})"
            )
    return 0


def _finite(obj: Any) -> Any:
    """NaN -> None, so that the JSON is strict (mjdrive-score writes NaN where no lap is)."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_finite(v) for v in obj]
    return obj
