"""``mjdrive-export``: a trained Q-network as ONNX (fp32 and int8) or TorchScript, checked.

    mjdrive-export runs/NAME/best.pt --onnx policy.onnx --int8 policy.int8.onnx --check
    mjdrive-export --pretrained paper-dynamic --onnx policy.onnx

The ONNX graph is three ``Gemm`` and two ``Relu`` nodes, input ``obs`` ``(batch, 10)``
float32, output ``q_values`` ``(batch, 7)``; the greedy action is their argmax. It is written by
torch's TorchScript-based exporter (``dynamo=False``): the newer exporter needs onnxscript,
which is no dependency here. The int8 variant is ONNX Runtime's dynamic quantisation (int8
weights, activations quantised per run): no calibration set, and the graph stays small.
``--check`` records real env states and reports how closely the exports decide like torch.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import torch
from mjdrive.train.agent.q_network import QNetwork
from mjdrive.train.policies.export_parity import (
    FP32_RTOL,
    compare,
    drive,
    record_states,
)
from mjdrive.train.policies.torch_policy import load_policy
from mjdrive.train.runs.checkpoint import CheckpointError

from mjdrive.onnx_policy import OnnxPolicy

__all__ = ["load_q_network", "export_onnx", "export_torchscript", "quantize_int8", "check", "main"]


def load_q_network(source: str | os.PathLike) -> tuple[QNetwork, dict]:
    """The Q-network (eval mode, CPU) and meta of a checkpoint, run folder or shipped policy.

    Args:
        source: best.pt / checkpoint.pt / run folder, or ``"pretrained:NAME"``.

    Raises:
        CheckpointError: missing or corrupt checkpoint; ValueError: unknown pretrained name.
    """
    policy = load_policy(source, "cpu")
    return policy.q_net.eval(), policy.meta


def _out(path: str | os.PathLike) -> Path:
    path = Path(path)
    if path.is_dir():
        raise ValueError(f"output {path} is a folder; give a file name such as policy.onnx")
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def export_onnx(q_net: QNetwork, path: str | os.PathLike, opset: int = 17) -> Path:
    """Write ``q_net`` as ONNX (dynamic batch); returns the path."""
    path = _out(path)
    torch.onnx.export(
        q_net.eval(),
        (torch.zeros(1, q_net.obs_dim),),
        str(path),
        dynamo=False,
        input_names=["obs"],
        output_names=["q_values"],
        opset_version=opset,
        dynamic_axes={"obs": {0: "batch"}, "q_values": {0: "batch"}},
    )
    return path


def export_torchscript(q_net: QNetwork, path: str | os.PathLike) -> Path:
    """Write ``q_net`` as TorchScript (``torch.jit.load(path)(obs)`` gives the Q-values)."""
    path = _out(path)
    torch.jit.script(q_net.eval()).save(str(path))
    return path


def quantize_int8(onnx_path: str | os.PathLike, out_path: str | os.PathLike) -> Path:
    """ONNX Runtime dynamic 8-bit quantisation of an fp32 export (shape inference first).

    Weights are quantised per output channel to uint8 (U8U8), not int8: with int8 weights
    ONNX Runtime's x86 kernels (AVX2 / AVX-512 ``VPMADDUBSW``) can saturate (a caveat of its
    quantisation docs), which showed on the paper policy as Q errors larger than the Q-values
    on some recorded states.
    """
    from onnxruntime.quantization import QuantType, quantize_dynamic
    from onnxruntime.quantization.shape_inference import quant_pre_process

    out_path = _out(out_path)
    with tempfile.TemporaryDirectory() as tmp:
        pre = os.path.join(tmp, "pre.onnx")
        quant_pre_process(str(onnx_path), pre)
        quantize_dynamic(pre, str(out_path), weight_type=QuantType.QUInt8, per_channel=True)
    return out_path


def check(
    q_net: QNetwork,
    onnx_path: str | os.PathLike,
    int8_path: str | os.PathLike,
    *,
    track: str = "paper",
    n_states: int = 10_000,
    epsilon: float = 0.1,
    seed: int = 0,
    task_kwargs: dict | None = None,
    environment_kwargs: dict | None = None,
    torchscript_path: str | os.PathLike | None = None,
    drive_track: bool = True,
) -> dict:
    """Parity of the exports with torch on ``n_states`` recorded states, and int8 on the track.

    Returns:
        ``states`` (how they were recorded), ``onnx_fp32`` (vs torch, see
        :func:`mjdrive.train.policies.export_parity.compare`), ``int8_vs_fp32`` (int8 against
        ONNX fp32),
        ``torchscript`` if given, and with ``drive_track`` the greedy fixed-start results
        ``drive_fp32`` and ``drive_int8`` (ONNX Runtime policies).
    """

    def torch_q(x: np.ndarray) -> np.ndarray:
        with torch.inference_mode():
            return q_net(torch.from_numpy(np.asarray(x, np.float32))).numpy()

    kw = {"task_kwargs": task_kwargs, "environment_kwargs": environment_kwargs}
    states = record_states(
        lambda o: int(torch_q(o[None])[0].argmax()),
        n_states,
        track,
        "dynamic",
        epsilon=epsilon,
        seed=seed,
        **kw,
    )
    q_ref = torch_q(states)
    fp32, int8 = OnnxPolicy(onnx_path), OnnxPolicy(int8_path)
    report = {
        "states": {
            "n": len(states),
            "track": track,
            "start": "dynamic",
            "epsilon": epsilon,
            "seed": seed,
            "driver": "torch greedy, epsilon-greedy",
        },
        "onnx_fp32": compare(q_ref, fp32.q_batch, states),
        "int8_vs_fp32": compare(
            np.concatenate([fp32.q_batch(s[None]) for s in states]), int8.q_batch, states
        ),
    }
    if torchscript_path is not None:
        ts = torch.jit.load(str(torchscript_path))
        with torch.inference_mode():
            report["torchscript"] = compare(
                q_ref, lambda x: ts(torch.from_numpy(np.asarray(x, np.float32))).numpy(), states
            )
    if drive_track:
        report["drive_fp32"] = drive(fp32, track, **kw)
        report["drive_int8"] = drive(int8, track, **kw)
    return report


def _lines(report: dict) -> list[str]:
    s = report["states"]
    out = [
        f"recorded {s['n']} states on {s['track']!r} ({s['driver']}, epsilon {s['epsilon']}, "
        f"{s['start']} starts, seed {s['seed']})"
    ]
    for key, label in (
        ("onnx_fp32", "ONNX fp32 vs torch"),
        ("torchscript", "TorchScript vs torch"),
        ("int8_vs_fp32", "ONNX int8 vs ONNX fp32"),
    ):
        if key in report:
            c = report[key]
            line = (
                f"{label}: same greedy action on {c['action_agreement']:.2%} of the states "
                f"({c['disagreements']} differ); max |dQ| {c['max_abs_q_diff']:.3g}, median "
                f"{c['median_abs_q_diff']:.3g} (|Q| up to {c['q_scale']:.3g}, median gap "
                f"between the two best actions {c['median_top2_gap']:.3g})"
            )
            if key != "int8_vs_fp32":
                ok = "within" if c["q_within_tolerance"] else "OUTSIDE"
                line += (
                    f"; {ok} tolerance {c['tolerance']:.3g}, {c['near_ties']} of the "
                    "differences near-ties"
                )
            out.append(line)
    for key, label in (("drive_fp32", "ONNX fp32"), ("drive_int8", "ONNX int8")):
        if key in report:
            d = report[key]
            t = f"{d['completion_time_min']:.2f} min" if d["completed"] else "-"
            out.append(
                f"{label} greedy from the fixed start: distance {d['distance']:.1f} m, "
                f"traversal {'yes' if d['completed'] else 'no'}, completion time {t}"
            )
    return out


def _passed(report: dict) -> bool:
    """fp32 (and TorchScript) within tolerance, and every action difference a near-tie."""
    keys = [k for k in ("onnx_fp32", "torchscript") if k in report]
    return all(
        report[k]["q_within_tolerance"] and report[k]["disagreements"] == report[k]["near_ties"]
        for k in keys
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mjdrive-export", description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoint", nargs="?", help="best.pt / checkpoint.pt, or a run folder")
    p.add_argument("--pretrained", metavar="NAME", help="export a shipped policy instead")
    p.add_argument("--onnx", metavar="OUT.onnx", help="write the fp32 ONNX model here")
    p.add_argument("--int8", metavar="OUT.onnx", help="write the int8 (dynamic) ONNX model here")
    p.add_argument("--torchscript", metavar="OUT.pt", help="write a TorchScript module here")
    p.add_argument(
        "--check",
        action="store_true",
        help="record env states and compare the exports with torch; drive int8",
    )
    p.add_argument("--states", type=int, default=10_000, help="states to record (default 10000)")
    p.add_argument(
        "--epsilon",
        type=float,
        default=0.1,
        help="random-action probability while recording (default 0.1)",
    )
    p.add_argument("--seed", type=int, default=0, help="recording seed (default 0)")
    p.add_argument("--track", default=None, help="track (default: the policy's)")
    p.add_argument("--no-drive", action="store_true", help="with --check: skip the track laps")
    p.add_argument("--json", metavar="PATH", help="with --check: write the report as JSON")
    return p


def main(argv: list[str] | None = None) -> int:
    """``mjdrive-export``; returns the exit code (1 when ``--check`` fails)."""
    p = _parser()
    args = p.parse_args(argv)
    if (args.checkpoint is None) == (args.pretrained is None):
        p.error("give a CHECKPOINT or --pretrained NAME (one of them)")
    if not (args.onnx or args.int8 or args.torchscript or args.check):
        p.error("nothing to do: give --onnx, --int8, --torchscript and/or --check")
    if args.states <= 0:
        p.error("--states must be > 0")
    source = args.checkpoint or f"pretrained:{args.pretrained}"
    try:
        q_net, meta = load_q_network(source)
    except (CheckpointError, ValueError) as exc:
        print(f"mjdrive-export: error: {exc}", file=sys.stderr)
        return 2
    cfg = meta.get("config") or {}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            onnx_path = args.onnx or (
                os.path.join(tmp, "fp32.onnx") if args.int8 or args.check else None
            )
            int8_path = args.int8 or (os.path.join(tmp, "int8.onnx") if args.check else None)
            if onnx_path:
                export_onnx(q_net, onnx_path)
            if int8_path and onnx_path:
                quantize_int8(onnx_path, int8_path)
            if args.torchscript:
                export_torchscript(q_net, args.torchscript)
        except (OSError, ValueError) as exc:
            print(f"mjdrive-export: error: {exc}", file=sys.stderr)
            return 2
        for flag, path in (
            ("onnx", args.onnx),
            ("int8", args.int8),
            ("torchscript", args.torchscript),
        ):
            if path:
                print(f"{flag}: {path} ({os.path.getsize(path)} bytes)")
        if not args.check or onnx_path is None or int8_path is None:
            return 0
        report = check(
            q_net,
            onnx_path,
            int8_path,
            track=args.track or cfg.get("track", "paper"),
            n_states=args.states,
            epsilon=args.epsilon,
            seed=args.seed,
            task_kwargs=cfg.get("task_kwargs"),
            environment_kwargs=cfg.get("environment_kwargs"),
            torchscript_path=args.torchscript,
            drive_track=not args.no_drive,
        )
    report["source"] = str(source)
    report["fp32_rtol"] = FP32_RTOL
    report["passed"] = _passed(report)
    print("\n".join(_lines(report)))
    print("parity: " + ("passed" if report["passed"] else "FAILED"))
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return 0 if report["passed"] else 1


if __name__ == "__main__":
    sys.exit(main())
