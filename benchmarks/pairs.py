"""Ratios measured as pairs: interleaved repeats, the median of the paired ratios, its spread.

A ratio of two speeds measured at different moments says as much about the machine's drift
as about the code: take the best of 3 repeats of A and of B, and a fast moment of A against a
slow one of B sets it. Here the measurements run interleaved, ``A B A B ...`` (or ``A B C A
B C ...``), each round's ``A / B`` is one paired ratio (both measured within seconds of each
other, under the same load), and the figure reported is the median of the paired ratios with
its spread (min-max and the quartiles). A moment that speeds or slows one round moves one
paired ratio, not the median.

    from benchmarks import pairs
    samples = pairs.interleave({"a": run_a, "b": run_b}, repeats=5)   # {name: [rate, ...]}
    s = pairs.ratio(samples["b"], samples["a"])                       # b / a, paired
    print(pairs.format_ratio(s))    # 1.234 [min 1.201, max 1.262; IQR 1.220-1.240; n 5]

:func:`machine_facts` is the machine a figure was measured on: CPU model, cores, load
average, Python and the mujoco/torch/numpy versions (read from the installed metadata, so
nothing heavy is imported).
"""

from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
from collections.abc import Callable, Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import TypeVar

T = TypeVar("T")


def interleave(
    measures: Mapping[str, Callable[[], T]],
    repeats: int,
    warmup: int = 0,
    alternate: bool = False,
) -> dict[str, list[T]]:
    """Calls every measurement once per round, in the order given (reversed on every other
    round where ``alternate``: A B, B A, A B ..., so neither is always the first), for
    ``repeats`` rounds after ``warmup`` untimed ones; ``{name: [round 0, round 1, ...]}``.

    Sample ``i`` of every name comes from round ``i``: :func:`ratio` pairs them by index. A
    measurement returns anything (a rate, or a tuple of clocks to pick rates from).
    """
    if repeats < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats}")
    for _ in range(warmup):
        for fn in measures.values():
            fn()
    out: dict[str, list[T]] = {name: [] for name in measures}
    order = list(measures.items())
    for i in range(repeats):
        for name, fn in order[::-1] if alternate and i % 2 else order:
            out[name].append(fn())
    return out


def paired(num: Sequence[float], den: Sequence[float]) -> list[float]:
    """``num[i] / den[i]`` for every round ``i`` (the two must have the same length)."""
    if len(num) != len(den):
        raise ValueError(f"unpaired samples: {len(num)} against {len(den)}")
    if not num:
        raise ValueError("no samples")
    return [float(a) / float(b) for a, b in zip(num, den, strict=True)]


def summary(values: Sequence[float]) -> dict:
    """``{"median", "min", "max", "q1", "q3", "n", "values"}`` of ``values`` (the quartiles by
    :func:`statistics.quantiles`, inclusive method; equal to the median for n < 2)."""
    v = [float(x) for x in values]
    if not v:
        raise ValueError("no values")
    med = statistics.median(v)
    q1, q3 = statistics.quantiles(v, n=4, method="inclusive")[::2] if len(v) > 1 else (med, med)
    return {"median": med, "min": min(v), "max": max(v), "q1": q1, "q3": q3, "n": len(v),
            "values": v}  # fmt: skip


def ratio(num: Sequence[float], den: Sequence[float]) -> dict:
    """The :func:`summary` of the paired ratios ``num[i] / den[i]``."""
    return summary(paired(num, den))


def best_of_ratio(num: Sequence[float], den: Sequence[float]) -> float:
    """``max(num) / max(den)``: the ratio of the bests, what the benchmarks reported before
    pairs (kept for comparison; it mixes moments)."""
    return max(num) / max(den)


def format_ratio(s: Mapping, digits: int = 3) -> str:
    """``median [min .., max ..; IQR q1-q3; n N]`` of a :func:`summary`."""
    f = f"{{:.{digits}f}}"
    return (
        f"{f.format(s['median'])} [min {f.format(s['min'])}, max {f.format(s['max'])}; "
        f"IQR {f.format(s['q1'])}-{f.format(s['q3'])}; n {s['n']}]"
    )


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The ``model name`` of /proc/cpuinfo (``platform.processor()`` where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average() -> list[float]:
    """The 1, 5 and 15 minute load averages (empty where the OS has none)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return []


def machine_facts() -> dict:
    """The machine and the versions a figure was measured with (``load_average`` now: call it
    before and after a run)."""
    return {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "load_average": load_average(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "mujoco": _version("mujoco"),
        "torch": _version("torch"),
        "numpy": _version("numpy"),
    }


def format_machine(facts: Mapping) -> str:
    """One line of :func:`machine_facts`."""
    load = ", ".join(f"{x:.2f}" for x in facts.get("load_average", []))
    return (
        f"cpu: {facts['cpu']} | cores: {facts['cores']} | load average (1/5/15 min): {load} | "
        f"python {facts['python']} | mujoco {facts['mujoco']} | torch {facts['torch']} | "
        f"numpy {facts['numpy']}"
    )


class LineWorker:
    """A worker process that answers one JSON line per request line (the benchmarks' workers:
    each measures in its own process, so that two checkouts or variants never share one).

    The process's first line is its ``ready`` report; :meth:`measure` sends one line and
    returns the answer.
    """

    def __init__(self, cmd: Sequence[str], cwd, env: Mapping[str, str]):
        self.proc = subprocess.Popen(
            list(cmd), cwd=cwd, env=dict(env), text=True,
            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
        )  # fmt: skip
        self.ready = self._read()

    def _read(self) -> dict:
        assert self.proc.stdout is not None
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError(f"worker exited with {self.proc.wait()}")
        return json.loads(line)

    def measure(self, request: object) -> dict:
        assert self.proc.stdin is not None
        self.proc.stdin.write(f"{request}\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        if self.proc.stdin:
            self.proc.stdin.close()
        try:
            self.proc.wait(30)
        except subprocess.TimeoutExpired:
            self.proc.kill()
