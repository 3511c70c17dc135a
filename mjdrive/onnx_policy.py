"""An exported ``.onnx`` Q-network as a greedy policy, run by ONNX Runtime (no torch).

In the core so that :func:`mjdrive.evaluation.load_policy` and ``mjdrive-score`` read an
``.onnx`` file without the trainer; ``mjdrive-export`` writes them.
"""

from __future__ import annotations

import os

import numpy as np

from mjdrive.policy import QPolicy

__all__ = ["OnnxPolicy"]


def _ort():
    try:
        import onnxruntime
    except ImportError as exc:
        raise ImportError(
            "ONNX policies need onnxruntime (and export needs onnx): pip install 'mjdrive[export]'"
        ) from exc
    return onnxruntime


class OnnxPolicy(QPolicy):
    """Greedy policy of an exported ``.onnx`` Q-network, run by ONNX Runtime on the CPU (a
    :class:`~mjdrive.evaluation.QPolicy`).

    Args:
        path: the ``.onnx`` file (input ``obs`` ``(batch, obs_dim)`` float32, output Q-values).
        threads: intra-op threads (1: one core, as on a small embedded CPU).
    """

    def __init__(self, path: str | os.PathLike, threads: int = 1) -> None:
        ort = _ort()
        if not os.path.isfile(path):
            raise ValueError(
                f"ONNX model {path} does not exist; write one with "
                "`mjdrive-export CHECKPOINT --onnx OUT.onnx`"
            )
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = int(threads)
        opts.inter_op_num_threads = 1
        try:
            self.session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            raise ValueError(
                f"ONNX model {path} cannot be loaded ({type(exc).__name__}: "
                f"{exc}); re-export it with mjdrive-export"
            ) from exc
        inp = self.session.get_inputs()[0]
        self.input_name = inp.name
        self.obs_dim = int(inp.shape[1])
        self.path = str(path)

    def q_batch(self, obs: np.ndarray) -> np.ndarray:
        """Q-values ``(n, n_actions)`` of ``(n, obs_dim)`` observations, in one run."""
        x = np.asarray(obs, dtype=np.float32).reshape(-1, self.obs_dim)
        return self.session.run(None, {self.input_name: x})[0]

    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Q-values of one observation, float64."""
        return self.q_batch(obs)[0].astype(np.float64)

    def act_batch(self, obs: np.ndarray) -> np.ndarray:
        return self.q_batch(obs).argmax(axis=1)

    def __call__(self, obs: np.ndarray) -> int:
        return int(self.q_batch(obs)[0].argmax())
