"""The options of ``mjdrive-reproduce`` (:mod:`.cli`): the parser (study, trainer, backend and
report options), their checks against the preset (:func:`resolve`), the hints for options
renamed or misspelt, and how many runs train at once by default (:func:`default_jobs`).

Every option is declared, with its help, here; ``--preset NAME`` picks a study config
(:data:`~mjdrive.train.study.presets.PRESETS`), which the study options and every
``mjdrive-train`` option override.
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import json
import os
from collections.abc import Sequence
from pathlib import Path

from mjdrive.train.config import TrainConfig, add_field_options
from mjdrive.train.study.presets import (
    PER_RUN_FIELDS,
    PRESETS,
    PROTOCOLS,
    StudyConfig,
    make_study,
    preset,
)

from mjdrive.analysis import stats

__all__ = [
    "PRESET_JOBS",
    "build_parser",
    "default_jobs",
    "jobs_note",
    "read_history",
    "resolve",
]

#: Options of mjdrive-reproduce before 0.2.0, and what says the same now.
RENAMED = {
    "--quick": "--preset quick",
    "--budget-minutes": "--max-wall-time SECONDS (the trainer's field; 20 min = 1200)",
    "--k-max": "--eps-k-max (the trainer's field)",
    "--extra-args": "the mjdrive-train options themselves, e.g. --num-envs 2 --save-buffer",
    "--seed": "--seeds N and --first-seed F",
    "--start": "--protocols fixed dynamic",
    "--name": "--out (runs are named <protocol>-s<seed>)",
    "--runs-dir": "--out",
}
#: Runs at once by default (``--jobs`` not given), per preset; any other preset gets
#: ``os.cpu_count()``. The reference study trains one run at a time with the whole machine.
PRESET_JOBS = {"reference": 1, "procgen": 1}
STUDY_OPTIONS = (
    "tracks",
    "protocols",
    "seeds",
    "first_seed",
    "generalization_seconds",
    "generalization_starts",
    "generalization_randomized",
    "generalization_jittered",
    "track_counts",
    "test_tracks",
)


def build_parser() -> argparse.ArgumentParser:
    """The parser: study, trainer, backend and report options."""
    p = argparse.ArgumentParser(
        prog="mjdrive-reproduce",
        allow_abbrev=False,
        description="Train fixed- and dynamic-start DQN runs over several seeds (and tracks), "
        "locally or on a Ray cluster, and aggregate them against the paper "
        "(docs/REPRODUCE.md).",
    )
    p.add_argument(
        "--preset",
        default=None,
        choices=sorted(PRESETS),
        help="the study config to start from (default: paper; with "
        "--aggregate-only, the folder's last recorded study); "
        "--list-presets shows them",
    )
    p.add_argument(
        "--list-presets", action="store_true", help="print every preset as JSON and exit"
    )
    p.add_argument("--out", default="results", help="output folder (default: results)")
    _add_study_options(p)
    t = p.add_argument_group(
        "trainer (mjdrive-train's options; they override the preset in every run)",
        argument_default=argparse.SUPPRESS,
    )
    add_field_options(t, exclude=tuple(PER_RUN_FIELDS))
    _add_backend_options(p)
    _add_report_options(p)
    return p


def _add_study_options(p: argparse.ArgumentParser) -> None:
    """The study's own options (tracks, protocols, seeds, generalisation), which override
    the preset's."""
    s = p.add_argument_group("study (override the preset)")
    s.add_argument(
        "--tracks",
        "--track",
        nargs="+",
        default=None,
        metavar="TRACK",
        help="tracks, one report each (under OUT/<track>/ when several)",
    )
    s.add_argument("--protocols", nargs="+", choices=PROTOCOLS, default=None)
    s.add_argument("--seeds", type=int, default=None, help="seeds per protocol and track")
    s.add_argument(
        "--first-seed",
        type=int,
        default=None,
        help="train seeds F..F+N-1, e.g. to add seeds to a study",
    )
    s.add_argument(
        "--no-generalization",
        action="store_true",
        help="skip the generalisation evaluation of best.pt",
    )
    s.add_argument(
        "--generalization-seconds",
        type=float,
        default=None,
        help="sim-time cap of each generalisation episode, s (0: the task's own)",
    )
    s.add_argument(
        "--generalization-starts",
        type=int,
        default=None,
        help="unseen start points per generalisation",
    )
    s.add_argument(
        "--generalization-randomized",
        type=int,
        default=None,
        help="domain-randomised episodes per generalisation",
    )
    s.add_argument(
        "--generalization-jittered",
        type=int,
        default=None,
        help="drives from the jittered fixed start (+/- 0.5 m, +/- 0.15 rad) per generalisation",
    )
    _add_procgen_options(s)


def _add_procgen_options(s) -> None:
    """The procgen study's options (``--tracks procgen``, the ``procgen`` preset)."""
    s.add_argument(
        "--track-counts",
        nargs="+",
        type=int,
        default=None,
        metavar="N",
        help="procgen study: one cell per N, its runs trained on N generated tracks",
    )
    s.add_argument(
        "--test-tracks",
        type=int,
        default=None,
        help="procgen study: unseen test tracks each final policy drives",
    )


def _add_backend_options(p: argparse.ArgumentParser) -> None:
    """Where the runs train: local processes or a Ray cluster, and how many at once."""
    b = p.add_argument_group("backend")
    b.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local: one process per run on this machine (default); ray: one Ray task per run",
    )
    b.add_argument(
        "--jobs",
        type=int,
        default=None,
        help="runs at once (local), or the CPUs of the local Ray cluster (default: 1 for "
        "the reference and procgen presets, one run at a time with the whole machine; "
        "os.cpu_count() for the others)",
    )
    b.add_argument(
        "--address",
        default=None,
        help="ray: join this cluster (auto, HOST:6379 or ray://HOST:10001) instead "
        "of starting a local one",
    )
    b.add_argument("--cpus-per-run", type=float, default=1.0, help="ray: CPUs per run")
    b.add_argument(
        "--gpus-per-run",
        type=float,
        default=0.0,
        help="ray: GPUs per run (0.5: two runs share a GPU)",
    )
    b.add_argument(
        "--max-retries",
        type=int,
        default=3,
        help="ray: retries of a run whose worker died (it resumes from its checkpoint)",
    )


def _add_report_options(p: argparse.ArgumentParser) -> None:
    """The aggregation: re-aggregate only, publish, the bootstrap's resamples."""
    r = p.add_argument_group("report")
    r.add_argument(
        "--aggregate-only",
        action="store_true",
        help="train nothing; re-aggregate the run folders already in OUT",
    )
    r.add_argument(
        "--publish",
        metavar="DIR",
        default=None,
        help="copy the report (summary.json, RESULTS.md, generalization.csv, figs/) to DIR, "
        "e.g. docs/results/latest",
    )
    r.add_argument(
        "--bootstrap-reps",
        type=int,
        default=stats.DEFAULT_REPS,
        help=f"bootstrap resamples of every interval (default {stats.DEFAULT_REPS})",
    )


def _renamed_hint(argv: Sequence[str]) -> str | None:
    for a in argv:
        opt = a.split("=", 1)[0]
        if opt in RENAMED:
            return f"{opt} is gone since 0.2.0; use {RENAMED[opt]}"
    return None


def _unknown_hint(parser: argparse.ArgumentParser, unknown: list[str]) -> str:
    options = [o for a in parser._actions for o in a.option_strings]
    bad = [u.split("=", 1)[0] for u in unknown if u.startswith("--")]
    hints = [
        f"{u} (did you mean {', '.join(m)}?)"
        if (m := difflib.get_close_matches(u, options, n=2))
        else u
        for u in bad
    ]
    return (
        f"unknown option(s) {', '.join(hints) or ' '.join(unknown)}; trainer options are "
        "the fields of TrainConfig (mjdrive-train --help)"
    )


def _last_study(out: Path) -> dict | None:
    """The study of the folder's last training invocation (one recorded before 0.2.0 as the
    preset it matches: quick or paper, with its generalisation cap)."""
    for h in reversed(read_history(out)):
        if h.get("study"):
            return h["study"]
        old = h.get("settings")
        if old:
            name = "quick" if old.get("quick") else "paper"
            base = {k: v for k, v in PRESETS[name].items() if k != "description"}
            if old.get("generalization_seconds") is not None:
                base["generalization_seconds"] = float(old["generalization_seconds"])
            return {**base, "preset": name}
    return None


def resolve(argv: Sequence[str]) -> tuple[argparse.Namespace, StudyConfig]:
    """Parse ``argv`` into the options and the validated study; exit 2 on a bad option,
    with the trainer's own message for a bad trainer value."""
    parser = build_parser()
    hint = _renamed_hint(argv)
    if hint:
        parser.error(hint)
    args, unknown = parser.parse_known_args(list(argv))
    if unknown:
        parser.error(_unknown_hint(parser, unknown))
    if args.list_presets:
        return args, StudyConfig()
    names = {f.name for f in dataclasses.fields(TrainConfig)}
    train = {k: v for k, v in vars(args).items() if k in names}
    if "hidden" in train:
        train["hidden"] = tuple(train["hidden"])
    overrides = {k: getattr(args, k) for k in STUDY_OPTIONS if getattr(args, k) is not None}
    if args.no_generalization:
        overrides["generalization"] = False
    for name, low in (("jobs", 1), ("max_retries", 0), ("bootstrap_reps", 1)):
        if getattr(args, name) is not None and getattr(args, name) < low:
            parser.error(f"--{name.replace('_', '-')} must be >= {low}")
    if not args.cpus_per_run > 0 or args.gpus_per_run < 0:
        parser.error("--cpus-per-run must be > 0 and --gpus-per-run >= 0")
    try:
        recorded = _last_study(Path(args.out)) if args.aggregate_only and not args.preset else None
        if recorded:
            study = make_study(recorded, **overrides, train=train)
        else:
            study = preset(args.preset or "paper", **overrides, train=train)
    except ValueError as exc:
        parser.error(str(exc))
    args.jobs_default = args.jobs is None
    if args.jobs_default:
        args.jobs = default_jobs(study.preset)
    return args, study


def default_jobs(preset_name: str) -> int:
    """Runs at once when ``--jobs`` is not given: :data:`PRESET_JOBS` of the study's preset,
    else ``os.cpu_count()``."""
    return PRESET_JOBS.get(preset_name, os.cpu_count() or 1)


def jobs_note(args: argparse.Namespace, study: StudyConfig) -> str:
    """One line saying how many runs train at once, and why."""
    what = "runs at once" if args.backend == "local" else "CPUs of the local Ray cluster"
    if not getattr(args, "jobs_default", False):
        return f"[reproduce] --jobs {args.jobs}: {what} (given)"
    if study.preset in PRESET_JOBS:
        why = " (one run at a time with the whole machine)" if args.jobs == 1 else ""
        return (
            f"[reproduce] --jobs {args.jobs}: {what}, the {study.preset} preset's default"
            f"{why}; pass --jobs N to change it"
        )
    return f"[reproduce] --jobs {args.jobs}: {what}, os.cpu_count() (pass --jobs N to change it)"


def read_history(out: Path) -> list[dict]:
    """The training invocations recorded in ``out/reproduce.json``."""
    path = out / "reproduce.json"
    if path.is_file():
        try:
            return json.loads(path.read_text(encoding="utf-8")).get("invocations", [])
        except (OSError, ValueError):
            return []
    return []
