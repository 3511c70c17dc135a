"""Per-decision latency at batch 1 on the CPU: torch, ONNX Runtime fp32 and int8, numpy.

    python benchmarks/inference_speed.py [--pretrained paper-dynamic | --checkpoint best.pt]
        [--decisions 20000] [--threads 1] [--json PATH]

A decision is what the car does every control step: one observation (a numpy float32
``(10,)``) in, the greedy action (an ``int``) out, conversions included. Each backend runs
``--warmup`` decisions, then ``--decisions`` timed one by one with ``time.perf_counter_ns``;
the median and the 99th percentile are reported in microseconds. One thread each by default
(``torch.set_num_threads``, ONNX Runtime ``intra_op_num_threads``), as on a small embedded CPU.
The observations are states recorded on the env (``--states``, driven by the policy itself).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime
import torch
from mjdrive.train.policies.export_parity import record_states
from mjdrive.train.policies.onnx_export import export_onnx, load_q_network, quantize_int8

import mjdrive
from mjdrive import pretrained
from mjdrive.onnx_policy import OnnxPolicy

if __package__ in (None, ""):  # `python benchmarks/<this>.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.pairs import cpu_model  # noqa: E402


def machine() -> dict:
    """What ran the benchmark."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "system": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "torch": torch.__version__,
        "onnxruntime": onnxruntime.__version__,
        "mjdrive": mjdrive.__version__,
        "load_average": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
    }


def latency(decide, states: np.ndarray, decisions: int, warmup: int) -> dict:
    """Median and p99 microseconds of ``decide(obs) -> int`` over ``decisions`` calls."""
    n = len(states)
    for i in range(warmup):
        decide(states[i % n])
    times = np.empty(decisions, dtype=np.int64)
    for i in range(decisions):
        obs = states[i % n]
        t0 = time.perf_counter_ns()
        decide(obs)
        times[i] = time.perf_counter_ns() - t0
    us = times / 1e3
    return {
        "median_us": float(np.median(us)),
        "p99_us": float(np.percentile(us, 99)),
        "mean_us": float(us.mean()),
        "decisions": decisions,
    }


def backends(source: str, folder: str, threads: int) -> dict:
    """``name -> decide(obs) -> int`` for each backend (ONNX files written to ``folder``)."""
    q_net, _ = load_q_network(source)
    torch.set_num_threads(threads)

    def torch_decide(obs):
        with torch.inference_mode():
            return int(q_net(torch.from_numpy(obs).unsqueeze(0)).argmax())

    fp32 = export_onnx(q_net, Path(folder) / "fp32.onnx")
    int8 = quantize_int8(fp32, Path(folder) / "int8.onnx")
    out = {
        "torch": torch_decide,
        "onnxruntime_fp32": OnnxPolicy(fp32, threads),
        "onnxruntime_int8": OnnxPolicy(int8, threads),
    }
    if source.startswith("pretrained:"):
        out["numpy_float64"] = pretrained.load(source.split(":", 1)[1])
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group()
    src.add_argument("--pretrained", default="paper-dynamic", help="a shipped policy")
    src.add_argument("--checkpoint", help="a best.pt / checkpoint.pt instead")
    p.add_argument("--decisions", type=int, default=20_000, help="timed decisions per backend")
    p.add_argument("--warmup", type=int, default=1_000, help="untimed decisions first")
    p.add_argument("--states", type=int, default=2_000, help="recorded env states to cycle")
    p.add_argument("--threads", type=int, default=1, help="CPU threads per backend")
    p.add_argument("--json", metavar="PATH", help="also write the results as JSON")
    args = p.parse_args(argv)
    source = args.checkpoint or f"pretrained:{args.pretrained}"
    with tempfile.TemporaryDirectory() as tmp:
        decide = backends(source, tmp, args.threads)
        track = (load_q_network(source)[1].get("config") or {}).get("track", "paper")
        states = record_states(decide["onnxruntime_fp32"], args.states, track, epsilon=0.1)
        results = {
            name: latency(fn, states, args.decisions, args.warmup) for name, fn in decide.items()
        }
    report = {
        "source": source,
        "batch": 1,
        "threads": args.threads,
        "machine": machine(),
        "results": results,
    }
    m = report["machine"]
    print(f"machine: {m['cpu']}, {m['cores']} cores, {m['system']}; load {m['load_average']}")
    print(
        f"torch {m['torch']}, onnxruntime {m['onnxruntime']}, numpy {m['numpy']}; "
        f"{source}, batch 1, {args.threads} thread(s), {args.decisions} decisions each"
    )
    print(f"{'backend':>18} {'median us':>10} {'p99 us':>10}")
    for name, r in results.items():
        print(f"{name:>18} {r['median_us']:10.1f} {r['p99_us']:10.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return report


if __name__ == "__main__":
    main()
