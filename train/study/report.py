"""The study's Markdown report, from the template ``templates/RESULTS.md``.

The template holds the prose, one ``string.Template`` section per part of the report
(``<!-- section: NAME -->``); this module fills in the numbers and the tables.

Why one module of ~440 lines: each function renders one section or table of the one
template, in the template's order, from the one summary.json; split, a reader following the
report would go back and forth between modules. The numbers themselves are computed
elsewhere (``summary``, ``protocol_aggregates``, ``rliable_stats``).
"""

from __future__ import annotations

import functools
import json
import math
from importlib import resources
from pathlib import Path
from string import Template
from typing import Any

from mjdrive.train.study.summary import AGG_METRICS, FAILURE_EPISODES, FRACTIONS

__all__ = [
    "PAPER_TRACK_M",
    "md_table",
    "paper_rows",
    "seeds_text",
    "write_results_md",
    "write_index_md",
]

#: The paper's results (shared/SPEC.md), shown beside ours.
PAPER_TRACK_M = 6845.0

PER_SEED_HEAD = (
    "run",
    "protocol",
    "seed",
    "finished",
    "episodes",
    "env steps",
    "wall (s)",
    "max greedy distance (m) @ episode",
    "stall episode",
    *(f"greedy (m) at {f:g} of run" for f in FRACTIONS),
    "first traversal: episode / env steps / wall (s)",
    "lap first -> best (min); final policy",
    "reduction",
)


@functools.cache
def sections() -> dict[str, Template]:
    """The template's sections by name."""
    text = (
        resources.files(__package__).joinpath("templates", "RESULTS.md").read_text(encoding="utf-8")
    )
    out = {}
    for part in text.split("<!-- section: ")[1:]:
        name, _, body = part.partition(" -->\n")
        out[name] = Template(body)
    return out


def _fill(section: str, **values: Any) -> str:
    return sections()[section].substitute(**values)


def md_table(head: list[str] | tuple[str, ...], rows: list[list[Any]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def _f(x, fmt: str = ".0f", none: str = "-") -> str:
    return none if x is None else format(x, fmt)


def _v(x) -> str:
    """A setting's value as the report shows it."""
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:g}"
    if isinstance(x, (list, dict)):
        return json.dumps(x)
    return str(x)


def _agg_cell(a: dict, fmt: str = ".0f") -> str:
    if not a or a.get("n", 0) == 0:
        return "-"
    return (
        f"{a['median']:{fmt}} [{a['q25']:{fmt}}, {a['q75']:{fmt}}]; IQM {a['iqm']:{fmt}} "
        f"({a['iqm_ci_low']:{fmt}}-{a['iqm_ci_high']:{fmt}}), n={a['n']}"
    )


def _med(a: dict, fmt: str = ".0f") -> str:
    return "-" if not a or a.get("n", 0) == 0 else format(a["median"], fmt)


def seeds_text(first: int, n: int) -> str:
    """``"3 (0-2)"``, or ``"1 (seed 4)"``."""
    return f"1 (seed {first})" if n == 1 else f"{n} ({first}-{first + n - 1})"


def paper_rows(agg: dict, track_len: float | None) -> list[list[str]]:
    """The rows of the table that puts the paper's results beside ours."""
    fx, dy = agg.get("fixed"), agg.get("dynamic")
    rows = []
    if fx:
        rows.append(
            [
                "fixed start, first ~1000 episodes (ours: the eps = 1 phase, training episodes)",
                "20-40 m per episode",
                f"{_med(fx['early_mean_distance'], '.1f')} m per episode",
            ]
        )
        rows.append(
            [
                "fixed start, episode 29 000 of 40 000 (ours: greedy at 72.5 % of the run)",
                "≈ 820 m",
                f"{_med(fx['distance_at_0.725'])} m",
            ]
        )
        rows.append(
            [
                "fixed start plateau (ours: max greedy distance; stall episode of total)",
                "≈ 960 m; no progress after episode 37 000 of 40 000",
                f"{_med(fx['max_distance'])} m; stall at episode {_med(fx['stall_episode'])} "
                f"of {_med(fx['episodes'])}",
            ]
        )
        rows.append(
            ["fixed start, full traversals", "none", f"{fx['traversed']} of {fx['n_runs']} seeds"]
        )
    if dy:
        length = f" of {track_len:.0f} m" if track_len else ""
        if dy["traversed"]:
            first = (
                f"episode {_med(dy['first_traversal_episode'])} "
                f"({_med(dy['first_traversal_env_steps'])} env steps, "
                f"{_med(dy['first_traversal_wall_time_s'])} s wall; "
                f"{dy['traversed']} of {dy['n_runs']} seeds{length})"
            )
            lap = (
                f"{_med(dy['lap_time_first_min'], '.2f')} min -> "
                f"{_med(dy['lap_time_final_min'], '.2f')} min, the final policy "
                f"(the fastest evaluation: {_med(dy['lap_time_best_min'], '.2f')} min)"
            )
        else:
            first = f"none in {dy['n_runs']} seeds{length}"
            lap = "- (no traversal)"
        rows.append(
            [
                "dynamic start: first full collision-free traversal",
                f"episodes 53 000-54 000 ({PAPER_TRACK_M:.0f} m)",
                first,
            ]
        )
        rows.append(
            [
                "lap time: first traversal -> after fine-tuning (reduction)",
                "11.0 min -> 6.2 min by episode 90 000 (-43 %)",
                lap,
            ]
        )
    return rows


def _per_seed_row(r: dict) -> list[str]:
    ft = (
        "-"
        if r["first_traversal_episode"] is None
        else f"{r['first_traversal_episode']} / {r['first_traversal_env_steps']} / "
        f"{_f(r['first_traversal_wall_time_s'])}"
    )
    lap = (
        "-"
        if r["lap_time_first_min"] is None
        else f"{_f(r['lap_time_first_min'], '.2f')} -> {_f(r['lap_time_best_min'], '.2f')}"
        f" (ep {_f(r['lap_time_best_episode'], 'd')}); "
        f"best.pt {_f(r.get('lap_time_final_min'), '.2f')}"
    )
    red = r["lap_time_reduction_pct"]
    return [
        r["run"],
        r["protocol"],
        r["seed"],
        "yes" if r["done"] else "no",
        r["episodes"],
        r["env_steps"],
        _f(r["wall_time_s"]),
        f"{_f(r['max_distance'], '.1f')} @ {_f(r['max_distance_episode'], 'd')}",
        _f(r["stall_episode"], "d"),
        *(_f(r["distance_at_fraction"][f"{f:g}"], ".1f") for f in FRACTIONS),
        ft,
        lap,
        "-" if red is None else f"{red:.0f} %",
    ]


def _aggregate_table(agg: dict) -> str:
    protos = list(agg)
    fmts = {
        "lap_time_first_min": ".2f",
        "lap_time_best_min": ".2f",
        "lap_time_final_min": ".2f",
        "early_mean_distance": ".1f",
        "max_distance": ".1f",
    }
    rows = [
        [
            "seeds with a full traversal",
            *(f"{agg[p]['traversed']} of {agg[p]['n_runs']}" for p in protos),
        ]
    ]
    rows += [
        [label, *(_agg_cell(agg[p][key], fmts.get(key, ".0f")) for p in protos)]
        for key, label in AGG_METRICS
    ]
    rows += [
        [
            f"greedy distance at {f:g} of the run (m)",
            *(_agg_cell(agg[p][f"distance_at_{f:g}"], ".1f") for p in protos),
        ]
        for f in FRACTIONS
    ]
    return md_table(["metric", *protos], rows)


def _study_text(s: dict, track_len: float | None) -> str:
    tracks = ", ".join(f"`{t}`" for t in s["tracks"])
    length = f" ({track_len:.0f} m start to goal)" if track_len else ""
    return (
        f"preset `{s.get('preset') or '-'}`, track {tracks}{length}, protocols "
        f"{', '.join(s['protocols'])}, seeds {seeds_text(s['first_seed'], s['seeds'])}"
        + (f", backend {s['backend']}" if s.get("backend") else "")
    )


def _differing(runs: list[dict], keys: list[str]) -> str:
    if not keys:
        return ""
    rows = [[r["run"], *(_v(r.get("train_settings", {}).get(k)) for k in keys)] for r in runs]
    return _fill("differing", table=md_table(["run", *keys], rows))


def _statistics(st: dict | None) -> str:
    if not st or not st.get("iqm"):
        return ""
    iqm_rows = [
        [p, v["n"], f"{v['iqm']:.1f}", f"{v['ci_low']:.1f}-{v['ci_high']:.1f}"]
        for p, v in st["iqm"].items()
    ]
    imp = st.get("improvement")
    improvement = (
        "P(dynamic > fixed) needs runs of both protocols."
        if not imp
        else f"P(dynamic > fixed), max greedy distance: **{imp['p']:.2f}** (95 % CI "
        f"{imp['ci_low']:.2f}-{imp['ci_high']:.2f}; {imp['n_x']} dynamic and "
        f"{imp['n_y']} fixed runs)."
    )
    curve = st.get("curve") or {}
    protos = [p for p in curve if p != "env_steps"]
    steps = curve.get("env_steps", [])
    picks = (
        sorted({0, len(steps) // 4, len(steps) // 2, 3 * len(steps) // 4, len(steps) - 1})
        if steps
        else []
    )
    curve_rows = [
        [
            f"{steps[i]:.0f}",
            *(
                f"{curve[p]['iqm'][i]:.1f} ({curve[p]['ci_low'][i]:.1f}"
                f"-{curve[p]['ci_high'][i]:.1f})"
                for p in protos
            ),
        ]
        for i in picks
    ]
    return _fill(
        "statistics",
        reps=st["reps"],
        improvement=improvement,
        iqm_table=md_table(
            ["protocol", "runs", "IQM max greedy distance (m)", "95 % CI (m)"], iqm_rows
        ),
        points=len(steps),
        curve_end=f"{steps[-1]:.0f}" if steps else "0",
        curve_table=md_table(["env steps", *(f"{p}: IQM (95 % CI), m" for p in protos)], curve_rows)
        if protos
        else "(no evaluations)",
    )


def _failures(runs: list[dict]) -> str:
    fails = [r for r in runs if r.get("failures")]
    if not fails:
        return ""
    rows = []
    for r in fails:
        f = r["failures"]
        share = {k: f"{v['failure_share']:.0%}" for k, v in f["features"].items()}
        a0, a1 = f["worst_bin_m"]
        prob = f["traversal_probability"]
        prob = "- (a bin never entered)" if not math.isfinite(prob) else f"{prob:.2g}"
        rows.append(
            [
                r["run"],
                f"{f['episodes']} (from {f['from_episode']})",
                prob,
                share.get("hairpin", "-"),
                share.get("corner", "-"),
                share.get("straight", "-"),
                f"{a0:.0f}-{a1:.0f} ({f['worst_bin_label']}): {f['worst_bin_hazard']:.2f}",
            ]
        )
    head = [
        "run",
        "episodes",
        "P(traversal)",
        "hairpin share",
        "corner share",
        "straight share",
        "most dangerous bin (m): failures per entry",
    ]
    return _fill("failures", failure_episodes=FAILURE_EPISODES, table=md_table(head, rows))


def _generalization(summary: dict) -> str:
    gen = summary.get("generalization")
    if gen:
        cells = list(dict.fromkeys(c for p in gen.values() for c in p))
        rows = [
            [
                proto,
                *(
                    "-"
                    if cell not in row
                    else f"{_f(row[cell]['completion_rate'], '.2f')} / "
                    f"{_f(row[cell]['distance_fraction'], '.3f')}"
                    for cell in cells
                ),
            ]
            for proto, row in gen.items()
        ]
        return _fill("generalization", table=md_table(["protocol", *cells], rows))
    if summary.get("generalization_note"):
        return _fill("generalization_note", note=summary["generalization_note"])
    return ""


def _code_text(code: dict | None) -> str:
    """ ", commit abc1234 (with local changes)" of an invocation's code record, if it has one."""
    if not code or not code.get("git_commit"):
        return ""
    dirty = " with local changes" if code.get("git_dirty") else ""
    return f", commit {code['git_commit'][:7]}{dirty}"


def write_results_md(summary: dict, path: Path) -> None:
    """Write one track's report (``RESULTS.md``) from its ``summary.json`` content."""
    mi = summary["machine"]
    machine = (
        f"- machine: `{mi['platform']}`, {mi['cpu_count']} CPUs"
        + (f", processor `{mi['processor']}`" if mi.get("processor") else "")
        + f", python {mi['python']}, torch {mi.get('torch')}, mujoco {mi.get('mujoco')}"
    )
    commands = "\n".join(
        f"- training command ({c['time']}{_code_text(c.get('code'))}): `{c['command']}`"
        for c in summary.get("train_commands", [])
    )
    shared = summary.get("shared_settings", {})
    c = summary["compute"]
    figures = (
        "\n".join(f"- [{Path(p).name}]({p})" for p in summary["figures"])
        if summary.get("figures")
        else summary.get("figures_note") or "none"
    )
    text = _fill(
        "report",
        generated=summary["generated"],
        machine=machine,
        train_commands=commands,
        command=summary["command"],
        study=_study_text(summary["settings"], summary.get("track_length_m")),
        shared_settings=", ".join(f"`{k}={_v(v)}`" for k, v in shared.items()) or "-",
        differing=_differing(summary["runs"], summary.get("differing_settings", [])),
        paper_track_m=f"{PAPER_TRACK_M:.0f}",
        paper_table=md_table(
            ["result", "paper", "ours"],
            paper_rows(summary["aggregate"], summary.get("track_length_m")),
        ),
        per_seed_table=md_table(PER_SEED_HEAD, [_per_seed_row(r) for r in summary["runs"]]),
        reps=summary.get("statistics", {}).get("reps", "-"),
        aggregate_table=_aggregate_table(summary["aggregate"]),
        statistics=_statistics(summary.get("statistics")),
        failures=_failures(summary["runs"]),
        runs=c["runs"],
        env_steps=c["env_steps"],
        episodes=c["episodes"],
        minutes=f"{c['wall_time_s'] / 60.0:.1f}",
        hours=f"{c['wall_time_s'] / 3600.0:.2f}",
        generalization=_generalization(summary),
        figures=figures,
    )
    path.write_text(text, encoding="utf-8")


def write_index_md(index: dict, path: Path) -> None:
    """Write the report of a study over several tracks: links and the cross-track IQM."""
    iqm_rows = [
        [p, v["n"], f"{v['iqm']:.3f}", f"{v['ci_low']:.3f}-{v['ci_high']:.3f}"]
        for p, v in index["iqm"].items()
    ]
    imp = index.get("improvement")
    text = _fill(
        "index",
        n_tracks=len(index["tracks"]),
        generated=index["generated"],
        command=index["command"],
        reps=index["reps"],
        links="\n".join(
            f"- `{t}`: [{d}/RESULTS.md]({d}/RESULTS.md)" for t, d in index["tracks"].items()
        ),
        iqm_table=md_table(
            ["protocol", "runs per track", "IQM distance fraction", "95 % CI"], iqm_rows
        ),
        improvement=(
            ""
            if not imp
            else f"P(dynamic > fixed), averaged over tracks: **{imp['p']:.2f}** (95 % CI "
            f"{imp['ci_low']:.2f}-{imp['ci_high']:.2f})."
        ),
    )
    path.write_text(text, encoding="utf-8")
