"""A threaded, batched vector env: N cars of a ``track`` task as one Gymnasium ``VectorEnv``.

    import gymnasium, mjdrive
    envs = gymnasium.make_vec("mjdrive/TrackDynamicStart-v1", num_envs=8,
                              vectorization_mode="vector_entry_point", num_threads=2)

or ``mjdrive.vector.TrackVectorEnv(8, "dynamic_start", num_threads=2)``. Bit-identical to N
single envs, autoreset mode SAME_STEP; see :class:`TrackVectorEnv` and docs/VECTOR.md.

Modules: ``env`` (the Gymnasium API; the task is :class:`mjdrive.rules.Rules` over the cars),
``procgen`` (:class:`ProcgenVectorEnv`: cars of a procgen task, each on its own generated
track), ``arguments`` (the argument checks), ``batch_physics`` (N ``MjData``, each car's
control step, its wall pool), ``pool`` (the thread pool).
"""

from mjdrive.vector.env import TrackVectorEnv
from mjdrive.vector.procgen import ProcgenVectorEnv

__all__ = ["ProcgenVectorEnv", "TrackVectorEnv"]
