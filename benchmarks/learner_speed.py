"""One learner update at its cost: what each speed switch buys, against the matmul roofline.

    python benchmarks/learner_speed.py --base /work/base-beae99c --repeats 7 \\
        --json docs/benchmarks/learner_speed.json | tee docs/benchmarks/learner_speed.txt

At the reference settings (the trainer's defaults: batch 128, hidden 256 x 256, Double DQN,
MSE, 3-step targets, gradient clip 10, Adam; one CPU thread) every variant runs in its own
worker process (this file with ``--worker``) on a replay of random transitions, and the
parent asks the workers for one measurement at a time, interleaved (``benchmarks.pairs``):

* ``reference``: every switch of ``train/agent/fast_paths.py`` off, the stock update;
* ``+<switch>``: the reference with one switch on (``fused_adam``, ``fast_clip``,
  ``layer_cache``, ``flush_denormal``, ``compile_update`` where torch.compile works here);
* ``defaults``: the trainer's defaults (every switch on but ``compile_update``), and
  ``defaults+compile``;
* ``base``: the learner of another checkout (``--base DIR``, e.g. beae99c; its own defaults),
  loaded as ``benchmarks/compare_commits.py`` loads a checkout;
* ``pieces``: the defaults' update phase by phase (the batch to tensors, the eq. 1 target,
  the online forward and loss, ``zero_grad`` and ``backward``, the clip, Adam's step), CPU
  time per phase;
* ``gemm``: the matrix products of one update alone (the same shapes, preallocated outputs),
  and ``matmul``: a ``128 x 256 @ 256 x 256`` product, whose GFLOP/s is the core's rate.

Updates/s are by CPU time (one thread: robust to other jobs); the minibatches are sampled
before the clock starts (the update's own host-to-tensor copies are timed). The roofline:
FLOPs per update (the update's matrix products, counted from the shapes; the elementwise
work, Adam's included, is under 1 % of them) / the ``matmul`` rate is the shortest an update
could take; ``fraction of roofline`` = that / the update's time. Every ratio is the median of
its paired ratios with its spread; the machine, its load and the versions are printed first.
The numpy actor and the pinned learner act on the actor side of ``--mode async``:
``benchmarks/train_speed.py --modes async`` with ``--no-numpy-actor`` or ``--no-pin-learner``
against without measures them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

if __package__ in (None, ""):  # `python benchmarks/learner_speed.py` from the repo root
    sys.path.append(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from benchmarks import pairs  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
#: The switches of fast_paths that act on the update (the others act on the actor side).
UPDATE_SWITCHES = ("fused_adam", "fast_clip", "layer_cache", "flush_denormal", "compile_update")
#: Every switch off (fast_paths.REFERENCE, written out: this file must not import torch).
REFERENCE = {
    "fused_adam": False,
    "fast_clip": False,
    "layer_cache": False,
    "compile_update": False,
    "numpy_actor": False,
    "flush_denormal": False,
    "pin_learner": False,
}

#: The worker: builds one learner (or the GEMM / matmul probe) and answers one JSON line per
#: request line (a number of repetitions) with its CPU and wall seconds.
WORKER = r"""
import importlib, json, sys, time
from pathlib import Path
import numpy as np
import torch

root, kind, spec = Path(sys.argv[1]).resolve(), sys.argv[2], json.loads(sys.argv[3])
torch.set_num_threads(1)

def imp(*names):  # the first of names that imports from inside root (an editable install
    for name in names:  # of another checkout may answer a name the root does not have)
        try:
            m = importlib.import_module(name)
        except ImportError:
            continue
        if root in Path(m.__file__).resolve().parents:
            return m
    raise SystemExit(f"none of {names} imports from {root}")

config = imp("mjdrive.train.config")
where = Path(config.__file__).resolve()
if root not in where.parents:
    raise SystemExit(f"mjdrive.train imports from {where}, not from {root}")
cfg = config.TrainConfig(device="cpu", torch_threads=1, **spec.get("overrides", {}))
B, hidden, obs_dim, n_act = cfg.batch_size, list(cfg.hidden), 10, 7

PHASES = {}
if kind in ("learner", "pieces"):
    Learner = imp("mjdrive.train.agent.learner", "mjdrive.train.learner").Learner
    Replay = imp("mjdrive.train.agent.replay_buffer", "mjdrive.train.replay_buffer").ReplayBuffer
    size = 100_000
    buf = Replay(size, obs_dim, seed=0)
    rng = np.random.default_rng(0)
    buf.add(rng.random((size, obs_dim)), rng.integers(0, n_act, size), rng.random(size),
            rng.random((size, obs_dim)), rng.random(size) < 0.01)
    batches = [buf.sample(B) for _ in range(64)]
    learner = Learner(cfg, obs_dim, n_act)
    t0 = time.perf_counter()
    for i in range(spec.get("warmup", 200)):  # compile_update compiles here
        learner.update(batches[i % 64])
    setup_s = time.perf_counter() - t0
    def run(n):
        for i in range(n):
            learner.update(batches[i % 64])
if kind == "pieces":  # this checkout's update (its config), phase by phase (CPU clock)
    lmod = imp("mjdrive.train.agent.learner")
    fp = imp("mjdrive.train.agent.fast_paths")
    clock = time.thread_time_ns
    PHASES.update(dict.fromkeys(("tensors", "target", "q_and_loss", "zero_grad+backward",
                                 "clip", "adam_step"), 0))
    def run(n):
        L = learner
        for i in range(n):
            t0 = clock()
            x = [torch.from_numpy(batches[i % 64][k]) for k in lmod.BATCH_KEYS]
            t1 = clock()
            y = lmod.td_target(L.q_net, L.q_net_target, x[2], x[3], x[4], L.discount,
                               cfg.double_dqn)
            t2 = clock()
            q = L.q_net(x[0]).gather(1, x[1].unsqueeze(1)).squeeze(1)
            loss = torch.nn.functional.mse_loss(q, y)
            t3 = clock()
            fp.zero_grad(L._params)
            loss.backward()
            t4 = clock()
            fp.clip_grad_norm(L._params, cfg.max_grad_norm)
            t5 = clock()
            L.optimizer.step()
            t6 = clock()
            for k, a, b in zip(PHASES, (t0, t1, t2, t3, t4, t5), (t1, t2, t3, t4, t5, t6)):
                PHASES[k] += b - a
elif kind == "gemm":  # the update's matrix products, shape for shape, nothing else
    torch.manual_seed(0)
    dims = [obs_dim, *hidden, n_act]
    W = [torch.randn(o, i) for i, o in zip(dims[:-1], dims[1:])]
    b = [torch.randn(o) for o in dims[1:]]
    X = [torch.randn(B, i) for i in dims[:-1]]
    Y = [torch.empty(B, o) for o in dims[1:]]
    G = [torch.randn(B, o) for o in dims[1:]]
    GW = [torch.empty(o, i) for i, o in zip(dims[:-1], dims[1:])]
    GX = [torch.empty(B, i) for i in dims[:-1]]
    forwards = 3 if cfg.double_dqn else 2
    def run(n):
        for _ in range(n):
            for _ in range(forwards):
                for k in range(len(W)):
                    torch.addmm(b[k], X[k], W[k].t(), out=Y[k])
            for k in range(len(W)):
                torch.mm(G[k].t(), X[k], out=GW[k])
                if k:
                    torch.mm(G[k], W[k], out=GX[k])
    setup_s = 0.0
    run(50)
elif kind == "matmul":
    h = hidden[-1]
    a, w, o = torch.randn(B, h), torch.randn(h, h), torch.empty(B, h)
    def run(n):
        for _ in range(n):
            torch.mm(a, w, out=o)
    setup_s = 0.0
    run(200)
print(json.dumps({"ready": True, "file": str(where), "setup_s": setup_s,
                  "batch": B, "hidden": hidden, "double_dqn": cfg.double_dqn}), flush=True)
for line in sys.stdin:
    if not line.strip():
        continue
    n = int(line)
    PHASES.update(dict.fromkeys(PHASES, 0))
    c, t = time.process_time(), time.perf_counter()
    run(n)
    print(json.dumps({"cpu": time.process_time() - c, "wall": time.perf_counter() - t, "n": n,
                      "phases_us": {k: v / 1e3 / n for k, v in PHASES.items()}}), flush=True)
"""


def update_flops(batch: int, widths: list[int], double_dqn: bool) -> dict:
    """FLOPs of one update's matrix products (a multiply-add counts 2): the forwards (online
    on s, target on s', and online on s' for Double DQN) and the backward of the first
    (weight gradients of every layer, input gradients of all but the first)."""
    layers = list(zip(widths[:-1], widths[1:], strict=True))
    forward = sum(2 * batch * i * o for i, o in layers)
    forwards = 3 if double_dqn else 2
    backward = 2 * forward - 2 * batch * layers[0][0] * layers[0][1]
    return {"forward": forward, "forwards": forwards, "backward": backward,
            "update": forwards * forward + backward}  # fmt: skip


class Worker(pairs.LineWorker):
    """One variant's worker process; ``measure(n)`` times ``n`` repetitions."""

    def __init__(self, root: Path, kind: str, spec: dict, python: str):
        from benchmarks.compare_commits import environment

        cmd = [python, "-c", WORKER, str(root), kind, json.dumps(spec)]
        super().__init__(cmd, root, environment(root))


def variants(
    base: Path | None, compile_ok: bool, warmup: int = 200
) -> dict[str, tuple[Path, str, dict]]:
    """``name -> (checkout, kind, spec)`` of every variant measured."""
    w = {"warmup": warmup}
    out: dict[str, tuple[Path, str, dict]] = {
        "reference": (ROOT, "learner", {**w, "overrides": REFERENCE})
    }
    for s in UPDATE_SWITCHES:
        if s != "compile_update" or compile_ok:
            out[f"+{s}"] = (ROOT, "learner", {**w, "overrides": {**REFERENCE, s: True}})
    out["defaults"] = (ROOT, "learner", w)
    if compile_ok:
        out["defaults+compile"] = (ROOT, "learner", {**w, "overrides": {"compile_update": True}})
    if base is not None:
        out["base"] = (base, "learner", w)
    out["pieces"] = (ROOT, "pieces", w)
    out["gemm"] = (ROOT, "gemm", {})
    out["matmul"] = (ROOT, "matmul", {})
    return out


def measure(args: argparse.Namespace) -> dict:
    python = args.python or sys.executable
    facts = pairs.machine_facts()
    base = Path(args.base).resolve() if args.base else None
    links = []
    if base is not None:
        from benchmarks.compare_commits import git_describe, prepare

        links = prepare(base, python)
    compile_ok = not args.no_compile and _compile_ok(python)
    specs = variants(base, compile_ok, args.warmup)
    counts = {"learner": args.updates, "pieces": args.updates, "gemm": args.updates,
              "matmul": 20 * args.updates}  # fmt: skip
    workers: dict[str, Worker] = {}
    try:
        for name, (root, kind, spec) in specs.items():
            workers[name] = Worker(root, kind, spec, python)
        measures = {name: (lambda name=name: workers[name].measure(counts[specs[name][1]]))
                    for name in specs}  # fmt: skip
        samples = pairs.interleave(measures, args.repeats, warmup=1, alternate=True)
    finally:
        for w in workers.values():
            w.close()
    rates = {name: [m["n"] / m["cpu"] for m in ms] for name, ms in samples.items()}
    phases = {k: pairs.summary([m["phases_us"][k] for m in samples["pieces"]])
              for k in samples["pieces"][0]["phases_us"]}  # fmt: skip
    ready = {name: w.ready for name, w in workers.items()}
    r = ready["reference"]
    flops = update_flops(r["batch"], [10, *r["hidden"], 7], r["double_dqn"])
    mm_flops = 2 * r["batch"] * r["hidden"][-1] ** 2
    gflops = [x * mm_flops / 1e9 for x in rates["matmul"]]
    out: dict = {
        "command": " ".join([os.path.basename(sys.argv[0]), *sys.argv[1:]]),
        "note": args.note,
        "machine": facts,
        "load_average_end": pairs.load_average(),
        "settings": {"repeats": args.repeats, "updates": args.updates, "batch": r["batch"],
                     "hidden": r["hidden"], "double_dqn": r["double_dqn"], "threads": 1},
        "flops_per_update": flops,
        "matmul_gflops": pairs.summary(gflops),
        "roofline_updates_per_s": pairs.summary([g * 1e9 / flops["update"] for g in gflops]),
        "files": {name: rd["file"] for name, rd in ready.items()},
        "setup_s": {name: rd["setup_s"] for name, rd in ready.items()},
        "compile_update": compile_ok,
        "updates_per_s": {n: pairs.summary(v) for n, v in rates.items() if n != "matmul"},
        "phases_us": phases,
        "gemm_us": pairs.summary([1e6 / x for x in rates["gemm"]]),
        "over_reference": {},
        "fraction_of_roofline": {},
    }  # fmt: skip
    if base is not None:
        out["base"] = {**git_describe(base), "links_made": links}
        out["over_base"] = {}
    for name, v in rates.items():
        if name in ("matmul", "gemm", "pieces"):
            continue
        out["over_reference"][name] = pairs.ratio(v, rates["reference"])
        if base is not None:
            out["over_base"][name] = pairs.ratio(v, rates["base"])
    for name, v in rates.items():
        if name != "matmul":  # the roofline's time per update / this variant's
            out["fraction_of_roofline"][name] = pairs.ratio(
                [u * flops["update"] / (g * 1e9) for u, g in zip(v, gflops, strict=True)],
                [1.0] * len(v),
            )
    return out


def _compile_ok(python: str) -> bool:
    code = "from mjdrive.train.agent.fast_paths import compile_unavailable as c; print(c() or '')"
    p = subprocess.run([python, "-c", code], cwd=ROOT, capture_output=True, text=True)
    why = p.stdout.strip() or (p.stderr.strip().splitlines() or [""])[-1]
    if p.returncode or why:
        print(f"compile_update not measured: {why}", file=sys.stderr)
        return False
    return True


def report_lines(out: dict) -> list[str]:
    s, f = out["settings"], out["flops_per_update"]
    lines = [
        *([f"NOTE: {out['note']}"] if out.get("note") else []),
        pairs.format_machine(out["machine"]),
        f"load average at the end {out['load_average_end']}",
        f"batch {s['batch']}, hidden {s['hidden']}, Double DQN {s['double_dqn']}, 1 thread; "
        f"{s['repeats']} interleaved rounds of {s['updates']} updates per variant (CPU time)",
    ]
    if "base" in out:
        b = out["base"]
        lines.append(f"base: {b['dir']} @ {b['commit'][:10]} {b['subject']}")
    lines += [
        "",
        f"FLOPs per update (matrix products): {f['update'] / 1e6:.1f} M = {f['forwards']} "
        f"forwards x {f['forward'] / 1e6:.1f} M + backward {f['backward'] / 1e6:.1f} M",
        f"matmul 128x256 @ 256x256: {pairs.format_ratio(out['matmul_gflops'], 1)} GFLOP/s",
        f"roofline (FLOPs / matmul rate): "
        f"{pairs.format_ratio(out['roofline_updates_per_s'], 0)} updates/s",
        "",
        f"  {'variant':<18} {'updates/s':>9}   {'/ reference':<44} "
        f"{'/ base' if 'base' in out else ''}",
    ]
    for name, u in out["updates_per_s"].items():
        ref = out["over_reference"].get(name)
        base = out.get("over_base", {}).get(name)
        lines.append(
            f"  {name:<18} {u['median']:9.0f}   {pairs.format_ratio(ref) if ref else '':<44} "
            f"{pairs.format_ratio(base) if base else ''}"
        )
    ph = out["phases_us"]
    lines += ["", "  the defaults' update phase by phase (pieces; CPU us per update, medians; the "
              "lr schedule, flush-to-zero, target sync and statistics left out):"]  # fmt: skip
    for k, v in ph.items():
        lines.append(f"  {k:<20} {v['median']:7.1f}")
    lines.append(f"  {'sum':<20} {sum(v['median'] for v in ph.values()):7.1f}   (the update's "
                 f"matrix products alone, gemm: {out['gemm_us']['median']:.1f})")  # fmt: skip
    lines += ["", "  fraction of roofline (roofline time per update / the variant's):"]
    for name, r in out["fraction_of_roofline"].items():
        lines.append(f"  {name:<18} {pairs.format_ratio(r)}")
    lines.append("")
    lines.append("setup seconds per worker (compile_update compiles here): " + ", ".join(
        f"{k} {v:.1f}" for k, v in out["setup_s"].items() if v))  # fmt: skip
    return lines


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--base", metavar="DIR", help="another checkout whose learner to measure")
    p.add_argument("--repeats", type=int, default=7, help="interleaved rounds (pairs)")
    p.add_argument("--updates", type=int, default=300, help="updates per measurement")
    p.add_argument("--warmup", type=int, default=200, help="untimed updates per worker first")
    p.add_argument("--no-compile", action="store_true", help="skip the compile_update rows")
    p.add_argument("--python", help="interpreter of the workers (default: this one)")
    p.add_argument("--json", metavar="PATH", help="write every figure to PATH")
    p.add_argument("--note", help="a line printed first and kept in the JSON (the conditions)")
    args = p.parse_args(argv)
    if args.repeats < 1 or args.updates < 1:
        p.error("--repeats and --updates must be >= 1")
    if args.base and not (Path(args.base) / "mjdrive" / "__init__.py").is_file():
        p.error(f"--base {args.base} is not a mjdrive checkout")
    out = measure(args)
    print("\n".join(report_lines(out)))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2) + "\n", encoding="utf-8")
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
