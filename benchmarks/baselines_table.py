"""docs/BASELINES.md from the rows' JSONs: per track and action id, one line per agent.

    python benchmarks/baselines.py table            # reads runs/baselines/, writes the page

Each line aggregates the agent's seeds: the score's IQM across seeds with its 95 %
stratified-bootstrap interval (rliable, through ``mjdrive.analysis.stats.aggregate``, the
helper the study's ``train/study/rliable_stats.py`` uses too), the completion rates, the lap,
env steps, wall clock, machine and the command. A line with no scored seed says "not yet run".
The page's prose is ``benchmarks/baselines_template.md``; the README's top rows (between
``<!-- baselines:top -->`` and ``<!-- /baselines:top -->``) are rewritten alongside.
"""

from __future__ import annotations

import json
import math
import re
import shlex
from pathlib import Path
from string import Template

from benchmarks.baseline_agents import AGENTS, ZOO, Agent
from benchmarks.baseline_runs import ROW, SCORE, SCORE_BEST, TRAIN, Row

__all__ = ["collect", "agent_line", "section", "write_page", "top_rows"]

TEMPLATE = Path(__file__).with_name("baselines_template.md")
TRACK_TITLES = {"paper": "paper (dynamic start)", "technical": "technical (dynamic start)"}
HEADER = (
    "| agent | score: IQM [95 % CI] | per seed | completed: jittered fixed / unseen | "
    "lap, sim min | env steps | wall clock (training) | machine | command |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)
NOT_RUN = "not yet run"
README_MARKERS = ("<!-- baselines:top -->", "<!-- /baselines:top -->")


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def collect(out: str | Path, track: str, agent: Agent, score_file: str = SCORE) -> list[dict]:
    """The scored seeds of ``agent`` on ``track`` under ``out``: ``{"seed", "score",
    "train"}`` each (the score JSON and train.json), by seed."""
    rows = []
    for folder in sorted(Path(out, track).glob(f"{agent.name}-s*")):
        m = re.fullmatch(rf"{re.escape(agent.name)}-s(\d+)", folder.name)
        score = _read(folder / score_file)
        if m and score is not None:
            rows.append(
                {
                    "seed": int(m.group(1)),
                    "score": score,
                    "row": _read(folder / ROW) or {},
                    "train": _read(folder / TRAIN) or {},
                }
            )
    return sorted(rows, key=lambda r: r["seed"])


def _duration(seconds: float) -> str:
    return f"{seconds / 3600:.1f} h" if seconds >= 5400 else f"{seconds / 60:.0f} min"


def _median(values: list[float]) -> float:
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def _command(agent: Agent, track: str, steps: int) -> str:
    cmd = Row(agent, track, 0, steps).command().replace("--seed 0", "--seed S")
    return f"`{cmd}`"


def agent_line(agent: Agent, track: str, seeds: list[dict], steps: int, title: str = "") -> dict:
    """One line of a section: the cells, and the IQM (None when no seed is scored)."""
    from mjdrive.analysis.stats import aggregate

    title = title or agent.title
    command = _command(agent, track, steps)
    if not seeds:
        cells = [title, NOT_RUN, "-", "-", "-", "-", "-", "-", command]
        return {"cells": cells, "iqm": None, "title": title}
    scores = [s["score"]["score"] for s in seeds]
    agg = aggregate(scores)
    fixed = sum(s["score"]["completion_rate_jittered_fixed"] for s in seeds) / len(seeds)
    unseen = sum(s["score"]["completion_rate_unseen_starts"] for s in seeds) / len(seeds)
    laps = [
        lap
        for s in seeds
        if (lap := s["score"].get("lap_min_median")) is not None and math.isfinite(lap)
    ]
    lap = f"{_median(laps):.2f} ({len(laps)} of {len(seeds)} seeds)" if laps else "-"
    steps_done = [s["train"].get("env_steps") for s in seeds if s["train"].get("env_steps")]
    walls = [s["train"]["wall_time_s"] for s in seeds if s["train"].get("wall_time_s")]
    machines = sorted(
        {f"{m['cpu']}, {m['cores']} cores" for s in seeds if (m := s["train"].get("machine"))}
    )
    cells = [
        title,
        f"**{agg['iqm']:.3f}** [{agg['iqm_ci_low']:.3f}, {agg['iqm_ci_high']:.3f}], "
        f"{len(seeds)} seed{'s' * (len(seeds) > 1)}",
        " / ".join(f"{s['seed']}: {s['score']['score']:.3f}" for s in seeds),
        f"{fixed:.0%} / {unseen:.0%}",
        lap,
        f"{_median(steps_done) / 1e6:.2f} M" if steps_done else "-",
        f"{_duration(_median(walls))} (median)" if walls else "-",
        "; ".join(machines) or "-",
        command,
    ]
    return {"cells": cells, "iqm": agg["iqm"], "title": title}


def _lines(out, track: str, continuous: bool, steps: int) -> list[dict]:
    lines = []
    for agent in AGENTS.values():
        if agent.continuous != continuous:
            continue
        lines.append(agent_line(agent, track, collect(out, track, agent), steps))
        if not agent.is_sb3:
            best = collect(out, track, agent, SCORE_BEST)
            lines.append(agent_line(agent, track, best, steps, f"{agent.title}, best.pt"))
    return lines


def section(lines: list[dict], track: str, continuous: bool) -> str:
    """The markdown of one track and action id, from its :func:`agent_line` lines."""
    kind = "continuous" if continuous else "discrete"
    env_id = next(a.env_id for a in AGENTS.values() if a.continuous == continuous)
    rows = "\n".join("| " + " | ".join(line["cells"]) + " |" for line in lines)
    return f"### {TRACK_TITLES.get(track, track)}, {kind}: `{env_id}`\n\n{HEADER}\n{rows}\n"


def top_rows(lines: dict, n: int = 3) -> str:
    """The README's table: the ``n`` best lines (by IQM) of each track, or "not yet run".

    Args:
        lines: ``{(track, continuous): [line, ...]}`` of :func:`agent_line`.
    """
    out = [
        "| track | agent (action id) | score: IQM [95 % CI] | completed: fixed / unseen |",
        "| --- | --- | --- | --- |",
    ]
    for track in dict.fromkeys(t for t, _ in lines):
        found = [(line, c) for (t, c), ls in lines.items() if t == track for line in ls]
        found = sorted((x for x in found if x[0]["iqm"] is not None), key=lambda x: -x[0]["iqm"])
        for line, c in found[:n]:
            kind = "continuous" if c else "discrete"
            out.append(
                f"| {track} | {line['title']} ({kind}) | {line['cells'][1]} | {line['cells'][3]} |"
            )
        if not found:
            out.append(f"| {track} | {NOT_RUN} | - | - |")
    return "\n".join(out) + "\n"


def _agents_table() -> str:
    rows = [
        "| agent | trains on | cars | hyperparameters | from |",
        "| --- | --- | --- | --- | --- |",
    ]
    for a in AGENTS.values():
        hp = ", ".join(f"{k} {json.dumps(v)}" for k, v in a.hyperparameters.items()) or "-"
        rows.append(f"| `{a.name}` ({a.title}) | `{a.env_id}` | {a.n_envs} | {hp} | {a.source} |")
    return "\n".join(rows)


def budget(out, tracks, default: int) -> int:
    """The env-step budget of the scored rows under ``out`` (``default`` when there are none).

    Raises:
        ValueError: rows of several budgets (one page is one budget).
    """
    found = {
        s["row"].get("steps") for t in tracks for a in AGENTS.values() for s in collect(out, t, a)
    }
    found.discard(None)
    if len(found) > 1:
        raise ValueError(
            f"{out} holds rows of several budgets ({', '.join(map(str, sorted(found)))} env "
            "steps); a page is one budget: give --out a folder of one"
        )
    return found.pop() if found else default


def write_page(out, md, *, steps: int, tracks=("paper", "technical"), readme=None) -> Path:
    """Write the page ``md``, and the top rows into ``readme`` between its markers (if it
    has them); the budget is the rows' own (:func:`budget`), ``steps`` while none is scored."""
    from benchmarks.baselines import RUN_ORDER, SEEDS, plan

    steps = budget(out, tracks, steps)
    lines = {(t, c): _lines(out, t, c, steps) for t in tracks for c in (False, True)}
    sections = "\n".join(section(ls, t, c) for (t, c), ls in lines.items())
    commands = "\n".join(r.command() for r in plan(RUN_ORDER, tracks, SEEDS, steps))
    text = Template(TEMPLATE.read_text(encoding="utf-8")).substitute(
        steps=f"{steps:,}".replace(",", " "),
        steps_flag=steps,
        agents=_agents_table(),
        sections=sections,
        commands=commands,
        zoo_commit=ZOO["commit"],
        zoo_date=ZOO["date"],
        zoo_url=ZOO["repository"],
        out=shlex.quote(str(out)),
    )
    md = Path(md)
    md.write_text(text, encoding="utf-8")
    readme = Path(readme) if readme is not None else None
    if readme is not None and readme.is_file():
        old = readme.read_text(encoding="utf-8")
        start, end = README_MARKERS
        if start in old and end in old:
            head, rest = old.split(start, 1)
            _, tail = rest.split(end, 1)
            body = top_rows(lines)
            readme.write_text(f"{head}{start}\n{body}{end}{tail}", encoding="utf-8")
    return md
