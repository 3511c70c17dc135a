"""The tables of the study's report (:mod:`.report`) and how their cells are written: the
paper's results beside ours, one row per seed, the aggregate per protocol.
"""

from __future__ import annotations

import json
from typing import Any

from mjdrive.train.study.summary import AGG_METRICS, FRACTIONS

__all__ = [
    "PAPER_TRACK_M",
    "PER_SEED_HEAD",
    "md_table",
    "fnum",
    "setting_text",
    "seeds_text",
    "paper_rows",
    "per_seed_row",
    "aggregate_table",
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


def md_table(head: list[str] | tuple[str, ...], rows: list[list[Any]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def fnum(x, fmt: str = ".0f", none: str = "-") -> str:
    """``x`` formatted by ``fmt``, or ``none`` for a missing value."""
    return none if x is None else format(x, fmt)


def setting_text(x) -> str:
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


def per_seed_row(r: dict) -> list[str]:
    ft = (
        "-"
        if r["first_traversal_episode"] is None
        else f"{r['first_traversal_episode']} / {r['first_traversal_env_steps']} / "
        f"{fnum(r['first_traversal_wall_time_s'])}"
    )
    lap = (
        "-"
        if r["lap_time_first_min"] is None
        else f"{fnum(r['lap_time_first_min'], '.2f')} -> {fnum(r['lap_time_best_min'], '.2f')}"
        f" (ep {fnum(r['lap_time_best_episode'], 'd')}); "
        f"best.pt {fnum(r.get('lap_time_final_min'), '.2f')}"
    )
    red = r["lap_time_reduction_pct"]
    return [
        r["run"],
        r["protocol"],
        r["seed"],
        "yes" if r["done"] else "no",
        r["episodes"],
        r["env_steps"],
        fnum(r["wall_time_s"]),
        f"{fnum(r['max_distance'], '.1f')} @ {fnum(r['max_distance_episode'], 'd')}",
        fnum(r["stall_episode"], "d"),
        *(fnum(r["distance_at_fraction"][f"{f:g}"], ".1f") for f in FRACTIONS),
        ft,
        lap,
        "-" if red is None else f"{red:.0f} %",
    ]


def aggregate_table(agg: dict) -> str:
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
