"""The study's Markdown report, from the template ``templates/RESULTS.md``.

The template holds the prose, one ``string.Template`` section per part of the report
(``<!-- section: NAME -->``); this module fills in the numbers and the tables.

The tables are :mod:`.report_tables`'; the template and its optional sections are
:mod:`.report_sections`'. The numbers themselves are computed elsewhere (``summary``,
``protocol_aggregates``, ``rliable_stats``).
"""

from __future__ import annotations

from pathlib import Path

from mjdrive.train.study.report_sections import (
    code_text,
    differing_table,
    failures_section,
    fill,
    generalization_section,
    statistics_section,
    study_text,
)
from mjdrive.train.study.report_tables import (
    PAPER_TRACK_M,
    PER_SEED_HEAD,
    aggregate_table,
    md_table,
    paper_rows,
    per_seed_row,
    setting_text,
)

__all__ = ["write_results_md", "write_index_md"]


def write_results_md(summary: dict, path: Path) -> None:
    """Write one track's report (``RESULTS.md``) from its ``summary.json`` content."""
    mi = summary["machine"]
    machine = (
        f"- machine: `{mi['platform']}`, {mi['cpu_count']} CPUs"
        + (f", processor `{mi['processor']}`" if mi.get("processor") else "")
        + f", python {mi['python']}, torch {mi.get('torch')}, mujoco {mi.get('mujoco')}"
    )
    commands = "\n".join(
        f"- training command ({c['time']}{code_text(c.get('code'))}): `{c['command']}`"
        for c in summary.get("train_commands", [])
    )
    shared = summary.get("shared_settings", {})
    c = summary["compute"]
    figures = (
        "\n".join(f"- [{Path(p).name}]({p})" for p in summary["figures"])
        if summary.get("figures")
        else summary.get("figures_note") or "none"
    )
    text = fill(
        "report",
        generated=summary["generated"],
        machine=machine,
        train_commands=commands,
        command=summary["command"],
        study=study_text(summary["settings"], summary.get("track_length_m")),
        shared_settings=", ".join(f"`{k}={setting_text(v)}`" for k, v in shared.items()) or "-",
        differing=differing_table(summary["runs"], summary.get("differing_settings", [])),
        paper_track_m=f"{PAPER_TRACK_M:.0f}",
        paper_table=md_table(
            ["result", "paper", "ours"],
            paper_rows(summary["aggregate"], summary.get("track_length_m")),
        ),
        per_seed_table=md_table(PER_SEED_HEAD, [per_seed_row(r) for r in summary["runs"]]),
        reps=summary.get("statistics", {}).get("reps", "-"),
        aggregate_table=aggregate_table(summary["aggregate"]),
        statistics=statistics_section(summary.get("statistics")),
        failures=failures_section(summary["runs"]),
        runs=c["runs"],
        env_steps=c["env_steps"],
        episodes=c["episodes"],
        minutes=f"{c['wall_time_s'] / 60.0:.1f}",
        hours=f"{c['wall_time_s'] / 3600.0:.2f}",
        generalization=generalization_section(summary),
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
    text = fill(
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
