"""The speed tricks of the learner and the actor, each behind a named switch.

The reference DQN update (:meth:`mjdrive.train.agent.learner.Learner.update`) is written with
stock torch calls, as SB3's ``DQN.train()`` is. Each trick here replaces one of those calls
with a cheaper one on a small CPU update; each is a :class:`~mjdrive.train.config.TrainConfig`
switch, so that it can be turned off and measured (``benchmarks/learner_speed.py`` gives what
each buys, as interleaved pairs: docs/benchmarks/learner_speed.txt).

======================  =========================================  ======================
switch                  replaces                                   bits of the update
======================  =========================================  ======================
``fused_adam``          ``torch.optim.Adam(...)`` (foreach)        differ in the last bit
                        by ``Adam(..., fused=True)``               (another summation)
``fast_clip``           ``torch.nn.utils.clip_grad_norm_``         identical
                        and ``optimizer.zero_grad``
                        by :func:`clip_grad_norm` / :func:`zero_grad`
``layer_cache``         ``nn.Sequential`` forward by               identical
                        :class:`CachedQNetwork`
``compile_update``      eager loss and step by ``torch.compile``   may differ (fused
                        (:func:`compile_update`)                   kernels); off by default
``numpy_actor``         the async actor's torch forward by         actions may differ on
                        :class:`NumpyGreedy`                       a near-tie
``flush_denormal``      IEEE denormals during an update by         differ only below
                        flush-to-zero (:func:`flush_denormal`)     1.2e-38
``pin_learner``         the scheduler's core choice by a pinned    identical
                        learner process (``actor_learner.affinity``)
======================  =========================================  ======================

The defaults are the switches on (but ``compile_update``), which is what the trainer did
before the switches existed: a default run repeats one of then bit for bit
(docs/benchmarks/sync_parity.txt). :data:`REFERENCE` turns every one off: the update is then
the stock one, line for line.
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Callable, Iterable, Iterator, Sequence

import numpy as np
import torch
import torch.nn.functional as F
from mjdrive.train.agent.q_network import QNetwork
from torch import nn

from mjdrive.evaluation import mlp_q_values

__all__ = [
    "SWITCHES",
    "REFERENCE",
    "CachedQNetwork",
    "NumpyGreedy",
    "clip_grad_norm",
    "zero_grad",
    "make_adam",
    "flush_denormal",
    "compile_update",
    "compile_unavailable",
    "CompileUnavailable",
    "keep_implementation",
]

#: The TrainConfig fields that switch a fast path on (see the table above).
SWITCHES = (
    "fused_adam",
    "fast_clip",
    "layer_cache",
    "compile_update",
    "numpy_actor",
    "flush_denormal",
    "pin_learner",
)
#: Every switch off: the stock update (``TrainConfig(**REFERENCE)``).
REFERENCE = dict.fromkeys(SWITCHES, False)


# --- layer_cache ---------------------------------------------------------------------------
class CachedQNetwork(QNetwork):
    """:class:`QNetwork` whose forward runs ``F.linear`` / ``relu_`` on its own Linear
    parameters, looked up once, instead of a module call per Linear and ReLU of
    ``self.net``: the same arithmetic, op for op (the same bits), with less Python per small
    forward. Its state dict is :class:`QNetwork`'s (the same keys).

    The cache holds the ``nn.Parameter`` objects, which ``.to()``, ``share_memory_()``,
    ``copy.deepcopy`` and an in-place ``load_state_dict`` keep; ``load_state_dict(...,
    assign=True)`` swaps them, so it rebuilds the cache.
    """

    def __init__(self, obs_dim: int, n_actions: int, hidden: Sequence[int] = (256, 256)) -> None:
        super().__init__(obs_dim, n_actions, hidden)
        self._cache()

    def _cache(self) -> None:
        self._layers = tuple((m.weight, m.bias) for m in self.net if isinstance(m, nn.Linear))

    def load_state_dict(self, state_dict, strict=True, assign=False):
        out = super().load_state_dict(state_dict, strict=strict, assign=assign)
        self._cache()
        return out

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """Q-values, shape ``(batch, n_actions)``: ``self.net(obs)``, bit for bit."""
        x = obs
        for weight, bias in self._layers[:-1]:
            x = torch.relu_(F.linear(x, weight, bias))
        weight, bias = self._layers[-1]
        return F.linear(x, weight, bias)


# --- numpy_actor ---------------------------------------------------------------------------
class NumpyGreedy:
    """``argmax_a Q(obs, a)`` of a CPU float32 :class:`QNetwork`, computed by numpy on views
    of its weights (:func:`mjdrive.evaluation.mlp_q_values`, the forward of the shipped
    policies). The views are made once: weights copied into the network in place (the
    actor-learner's hand-over) show through.

    For the actor-learner's actor, one small batch per env step right after the env step,
    when the caches are cold. The Q-values can differ from torch's in the last bits (another
    matrix product), so a near-tie may pick another action: the synchronous loop, which must
    repeat a run exactly, keeps the torch forward.

    Raises:
        ValueError: the weights are not float32 on the CPU.
    """

    def __init__(self, q_net: nn.Module) -> None:
        linears = [m for m in q_net.modules() if isinstance(m, nn.Linear)]
        if not linears or any(
            m.weight.device.type != "cpu" or m.weight.dtype != torch.float32 for m in linears
        ):
            raise ValueError(
                "numpy_actor needs a Q-network of float32 weights on the CPU; move it there "
                "(.cpu().float()) or turn the switch off (--no-numpy-actor)"
            )
        self.layers = tuple((m.weight.detach().numpy(), m.bias.detach().numpy()) for m in linears)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return mlp_q_values(self.layers, np.asarray(obs, dtype=np.float32)).argmax(axis=1)


# --- fast_clip -----------------------------------------------------------------------------
def zero_grad(params: Sequence[torch.Tensor]) -> None:
    """``optimizer.zero_grad(set_to_none=True)`` on a parameter list looked up once."""
    for p in params:
        p.grad = None


def clip_grad_norm(params: Sequence[torch.Tensor], max_norm: float) -> None:
    """``torch.nn.utils.clip_grad_norm_(params, max_norm)``, bit for bit, for less CPU: the
    same per-tensor norms, total norm and clamped scale, without the per-call grouping of
    tensors by device and dtype. On other devices torch's own (foreach) version runs."""
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return
    if grads[0].device.type != "cpu":
        torch.nn.utils.clip_grad_norm_(params, max_norm)
        return
    total = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in grads]))
    scale = torch.clamp(max_norm / (total + 1e-6), max=1.0)
    for g in grads:
        g.mul_(scale)


# --- fused_adam ----------------------------------------------------------------------------
def make_adam(params: Iterable[torch.Tensor], lr: float, fused: bool) -> torch.optim.Adam:
    """``torch.optim.Adam(params, lr=lr)``; with ``fused``, its fused kernel (one kernel for
    every parameter), falling back to the stock one where the device has none."""
    params = list(params)
    if fused:
        try:
            return torch.optim.Adam(params, lr=lr, fused=True)
        except (RuntimeError, TypeError, ValueError):  # no fused kernel for this device
            pass
    return torch.optim.Adam(params, lr=lr)


def keep_implementation(optimizer: torch.optim.Optimizer, loaded: Callable[[], None]) -> None:
    """Run ``loaded()`` (an ``optimizer.load_state_dict``) and keep the optimiser's own
    ``fused`` / ``foreach`` choice: a state dict carries the choice of the run that saved it,
    and a resume with the switch flipped must run the implementation it asked for."""
    keys = ("fused", "foreach")
    before = [{k: g.get(k) for k in keys} for g in optimizer.param_groups]
    loaded()
    for group, flags in zip(optimizer.param_groups, before, strict=True):
        group.update(flags)


# --- flush_denormal ------------------------------------------------------------------------
@contextlib.contextmanager
def flush_denormal(on: bool) -> Iterator[None]:
    """Flush denormal floats to zero inside the block (this thread's CPU FTZ/DAZ modes):
    Adam's second moments of dead ReLU units decay into the denormal range, where x86
    arithmetic is many times slower. Off again after the block (the env's physics keeps IEEE
    denormals)."""
    if not on:
        yield
        return
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)


# --- compile_update ------------------------------------------------------------------------
class CompileUnavailable(ValueError):
    """``compile_update`` was asked for and ``torch.compile`` cannot run here."""


def compile_unavailable(device: str | torch.device = "cpu") -> str | None:
    """Why ``torch.compile`` cannot build the update's kernels for ``device`` here, with the
    fix (``None``: it can). On the CPU, inductor compiles C++ kernels: it needs a compiler."""
    fix = "; or train without it (--no-compile-update, the default)"
    if not hasattr(torch, "compile"):
        return f"torch {torch.__version__} has no torch.compile; upgrade torch{fix}"
    cpu = str(device) in ("cpu", "auto") and not (
        str(device) == "auto" and torch.cuda.is_available()
    )
    if cpu and not any(shutil.which(cc) for cc in ("c++", "g++", "clang++")):
        return (
            "no C++ compiler (c++, g++ or clang++) on PATH, which inductor needs to build CPU "
            f"kernels; install one (e.g. apt-get install g++){fix}"
        )
    return None


def compile_update(fn: Callable, device: torch.device) -> Callable:
    """``torch.compile(fn)`` (inductor, static shapes: one batch size), checked first.

    Raises:
        CompileUnavailable: torch.compile cannot run here (:func:`compile_unavailable` says
            why and how to go on).
    """
    why = compile_unavailable(device)
    if why is not None:
        raise CompileUnavailable(f"compile_update: {why}")
    return torch.compile(fn, dynamic=False)
