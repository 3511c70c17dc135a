"""The template of the study's report (``templates/RESULTS.md``, one ``string.Template``
section per part: ``<!-- section: NAME -->``) and the parts of :mod:`.report` that fill a
section of their own or a line of the header: the study, the settings that differ between
runs, the statistics, the failures, the generalisation, the code of an invocation.
"""

from __future__ import annotations

import functools
import math
from importlib import resources
from string import Template
from typing import Any

from mjdrive.train.study.report_tables import fnum, md_table, seeds_text, setting_text
from mjdrive.train.study.summary import FAILURE_EPISODES

__all__ = [
    "sections",
    "fill",
    "study_text",
    "differing_table",
    "statistics_section",
    "failures_section",
    "generalization_section",
    "code_text",
]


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


def fill(section: str, **values: Any) -> str:
    return sections()[section].substitute(**values)


def study_text(s: dict, track_len: float | None) -> str:
    tracks = ", ".join(f"`{t}`" for t in s["tracks"])
    length = f" ({track_len:.0f} m start to goal)" if track_len else ""
    return (
        f"preset `{s.get('preset') or '-'}`, track {tracks}{length}, protocols "
        f"{', '.join(s['protocols'])}, seeds {seeds_text(s['first_seed'], s['seeds'])}"
        + (f", backend {s['backend']}" if s.get("backend") else "")
    )


def differing_table(runs: list[dict], keys: list[str]) -> str:
    if not keys:
        return ""
    rows = [
        [r["run"], *(setting_text(r.get("train_settings", {}).get(k)) for k in keys)] for r in runs
    ]
    return fill("differing", table=md_table(["run", *keys], rows))


def statistics_section(st: dict | None) -> str:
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
    return fill(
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


def failures_section(runs: list[dict]) -> str:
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
    return fill("failures", failure_episodes=FAILURE_EPISODES, table=md_table(head, rows))


def generalization_section(summary: dict) -> str:
    gen = summary.get("generalization")
    if gen:
        cells = list(dict.fromkeys(c for p in gen.values() for c in p))
        rows = [
            [
                proto,
                *(
                    "-"
                    if cell not in row
                    else f"{fnum(row[cell]['completion_rate'], '.2f')} / "
                    f"{fnum(row[cell]['distance_fraction'], '.3f')}"
                    for cell in cells
                ),
            ]
            for proto, row in gen.items()
        ]
        return fill("generalization", table=md_table(["protocol", *cells], rows))
    if summary.get("generalization_note"):
        return fill("generalization_note", note=summary["generalization_note"])
    return ""


def code_text(code: dict | None) -> str:
    """ ", commit abc1234 (with local changes)" of an invocation's code record, if it has one."""
    if not code or not code.get("git_commit"):
        return ""
    dirty = " with local changes" if code.get("git_dirty") else ""
    return f", commit {code['git_commit'][:7]}{dirty}"
