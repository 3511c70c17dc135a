"""``mjdrive-reproduce``: the paper's fixed-vs-dynamic study over seeds (and tracks), one
command, on this machine or a Ray cluster.

``--preset NAME`` picks a study config (:data:`~mjdrive.train.study.presets.PRESETS`); the
study options and every ``mjdrive-train`` option (the trainer's own names, ``--lr 1e-4``)
override it. Each run is trained from its config file ``OUT/runs/<run>.json``, then every track's
runs are aggregated into ``summary.json``, ``RESULTS.md`` and ``figs/`` (docs/REPRODUCE.md).

Exit codes: 0 every run finished, 1 a run failed (the others are still aggregated), 130
interrupted (rerun the same command to resume), 2 bad options, or ``--aggregate-only`` without
runs.

This module is the command: it records the invocation, trains the runs (``launch`` /
``ray_backend``), aggregates every track (``aggregate``) and publishes the report. The options,
their checks against the preset and the ``--jobs`` default are :mod:`.options`'.
"""

from __future__ import annotations

import contextlib
import json
import os
import shlex
import shutil
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from mjdrive.train.study.aggregate import aggregate_track, find_track_dirs, write_index
from mjdrive.train.study.launch import (
    EXIT_INTERRUPTED,
    map_local,
    plan_jobs,
    run_jobs_local,
    track_out,
)
from mjdrive.train.study.options import jobs_note, read_history, resolve
from mjdrive.train.study.presets import PRESETS, StudyConfig
from mjdrive.train.study.procgen_study import aggregate_procgen, plan_procgen_jobs

from mjdrive.analysis import stats
from mjdrive.procgen_env import PROCGEN_TRACK
from mjdrive.provenance import code_info, machine_info, now

__all__ = ["main"]


def _record_invocation(out: Path, command: str, study: StudyConfig, backend: str) -> None:
    history = read_history(out)
    history.append(
        {
            "time": now(),
            "command": command,
            "cwd": os.getcwd(),
            "study": study.to_dict(),
            "backend": backend,
            "machine": machine_info(),
            "code": code_info(),
        }
    )
    (out / "reproduce.json").write_text(
        json.dumps({"invocations": history}, indent=2) + "\n", encoding="utf-8"
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``mjdrive-reproduce``; returns the exit code (0, 1 a run failed, 130 interrupted)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    args, study = resolve(argv)
    if args.list_presets:
        print(json.dumps(PRESETS, indent=2))
        return 0
    command = shlex.join(["mjdrive-reproduce", *argv])
    if not (args.backend == "ray" and args.address):  # a joined cluster decides for itself
        print(jobs_note(args, study), flush=True)
    out = Path(args.out).resolve()  # absolute: the same path on every node
    out.mkdir(parents=True, exist_ok=True)
    try:
        stats.iqm([1.0])  # fail before hours of training when rliable is missing
    except ImportError as exc:
        print(f"mjdrive-reproduce: error: {exc}", file=sys.stderr)
        return 2
    with contextlib.ExitStack() as stack:
        backend = None
        if args.backend == "ray" and not args.aggregate_only:
            from mjdrive.train.study.ray_backend import RayBackend

            try:
                backend = stack.enter_context(
                    RayBackend(
                        args.address,
                        args.jobs,
                        args.cpus_per_run,
                        args.gpus_per_run,
                        args.max_retries,
                    )
                )
            except (ValueError, ConnectionError) as exc:
                print(f"mjdrive-reproduce: error: {exc}", file=sys.stderr)
                return 2
        return _study(args, study, out, command, backend)


def _study(args, study: StudyConfig, out: Path, command: str, backend) -> int:
    jobs = None
    status = 0
    procgen = PROCGEN_TRACK in study.tracks  # the procgen study: cells of track counts
    if args.aggregate_only:
        track_dirs = find_track_dirs(out)
        if not track_dirs:
            print(
                f"mjdrive-reproduce: error: no run folders under {out}/runs (or "
                f"{out}/<track>/runs)",
                file=sys.stderr,
            )
            return 2
    else:
        _record_invocation(out, command, study, args.backend)
        cells = len(study.track_counts) if procgen else len(study.tracks)
        n_runs = cells * len(study.protocols) * study.seeds
        shared = backend is not None or min(args.jobs, n_runs) > 1  # runs side by side
        plan = plan_procgen_jobs if procgen else plan_jobs
        jobs = plan(study, out, shared_machine=shared)
        todo = sum(not j.skipped for j in jobs)
        print(
            f"[reproduce] {len(jobs)} runs ({todo} to train) on the {args.backend} backend",
            flush=True,
        )
        t0 = time.monotonic()
        finished = backend.run(jobs) if backend else run_jobs_local(jobs, args.jobs)
        if not finished:
            print(f"[reproduce] interrupted; resume with: {command}", file=sys.stderr)
            return EXIT_INTERRUPTED
        print(f"[reproduce] training done in {time.monotonic() - t0:.0f} s", flush=True)
        failed = [j for j in jobs if j.returncode not in (None, 0)]
        if failed:
            status = 1
            print(
                "[reproduce] failed runs: "
                + ", ".join(f"{j.name} (exit {j.returncode}, {j.log})" for j in failed),
                file=sys.stderr,
            )
        track_dirs = list(dict.fromkeys(track_out(out, study, t) for t in study.tracks))

    def map_fn(fn, items):
        return backend.map(fn, items) if backend else map_local(fn, items, args.jobs)

    history = read_history(out)
    if procgen:
        _report_procgen(args, study, out, command, history, map_fn)
        return status
    summaries = {}
    for track_dir in track_dirs:
        s = aggregate_track(
            track_dir,
            study,
            command=command,
            history=history,
            map_fn=map_fn,
            jobs=jobs,
            backend=args.backend,
            from_runs=args.aggregate_only,
            reps=args.bootstrap_reps,
        )
        summaries[s["settings"]["tracks"][0]] = s
        print(
            f"[reproduce] wrote {track_dir / 'RESULTS.md'} and {track_dir / 'summary.json'} "
            f"({s['compute']['runs']} runs)",
            flush=True,
        )
    if len(track_dirs) > 1 or track_dirs[0] != out:
        write_index(out, summaries, command, reps=args.bootstrap_reps)
        print(f"[reproduce] wrote {out / 'RESULTS.md'} (all tracks)", flush=True)
    if args.publish:
        _publish(out, Path(args.publish))
    return status


def _report_procgen(args, study: StudyConfig, out: Path, command: str, history, map_fn) -> None:
    """The procgen study's evaluation and report (one for all its cells), then --publish."""
    s = aggregate_procgen(
        out,
        study,
        command=command,
        history=history,
        map_fn=map_fn,
        backend=args.backend,
        reps=args.bootstrap_reps,
    )
    n = sum(len(c["runs"]) for c in s["cells"].values())
    print(f"[reproduce] wrote {out / 'RESULTS.md'} and {out / 'summary.json'} ({n} runs)")
    if args.publish:
        _publish(out, Path(args.publish))


def _publish(out: Path, dest: Path) -> None:
    """Copy the report files of ``out`` (not the run folders) to ``dest``, replacing it."""
    if dest.resolve() == out:
        return
    if dest.exists():
        shutil.rmtree(dest)
    for src in sorted(out.rglob("*")):
        rel = src.relative_to(out)
        if "runs" in rel.parts or not src.is_file():
            continue
        if src.suffix in (".json", ".md", ".csv", ".png"):
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)
    print(f"[reproduce] published the report to {dest}", flush=True)


if __name__ == "__main__":
    sys.exit(main())
