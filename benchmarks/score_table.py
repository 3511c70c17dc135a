"""The table of docs/BENCHMARK.md from the score JSONs that ``mjdrive-score`` wrote.

    python benchmarks/score_table.py docs/benchmarks/scores/*.json

One row per JSON, sorted by track then score: the score, completion of the two streams, the
lap (median and IQR of the completed jittered fixed starts), the distance of the failed drives
and the protocol (env ids, episodes, seed, versions) each was run with.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path


def row(r: dict) -> str:
    iqr = r["lap_min_iqr"]
    lap = f"{r['lap_min_median']:.2f} ({iqr[0]:.2f}-{iqr[1]:.2f})" if iqr else "-"
    fail = r["failed_distance_median"]
    fail_text = "-" if fail is None or math.isnan(fail) else f"{fail:.0f}"
    v = r["versions"]
    return (
        f"| {r['label']} | {r['track']} | v{v['env']} | **{r['score']:.3f}** | "
        f"{r['completion_rate_jittered_fixed']:.0%} / {r['completion_rate_unseen_starts']:.0%} | "
        f"{lap} | {r['bound_lap_min']:.2f} | {fail_text} | {r['episodes']} + {r['episodes']}, "
        f"seed {r['seed']} | {v['mjdrive']} / mujoco {v['mujoco']} |"
    )


HEADER = (
    "| policy | track | env | score | completed (jittered fixed / unseen) | lap, median (IQR), "
    "sim min | bound (min) | failed drives: median distance (m) | drives | mjdrive / mujoco |\n"
    "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("scores", nargs="+", type=Path, help="JSON files of mjdrive-score")
    a = p.parse_args(argv)
    results = [json.loads(path.read_text()) for path in a.scores]
    results.sort(key=lambda r: (r["track"], -r["score"]))
    print(HEADER)
    for r in results:
        print(row(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
