"""dm_control-style loading of mjdrive tasks: ``mjdrive.suite.load("track", "dynamic_start")``.

Domains: ``track`` (one track: a shipped one, a CSV or a ``Track``) and ``procgen`` (the same
tasks on procedural tracks, one drawn per episode: ``mjdrive.suite.procgen``). Tasks tagged
``continuous`` take a ``BoundedArray`` action instead of the paper's discrete one.
"""

from __future__ import annotations

import inspect

from mjdrive import checks
from mjdrive.suite import procgen, track

_DOMAINS = {
    name: module
    for name, module in {"track": track, "procgen": procgen}.items()
    if inspect.ismodule(module) and hasattr(module, "SUITE")
}

#: ``(domain_name, task_name)`` pairs of every task.
ALL_TASKS = tuple(
    sorted((domain, task) for domain, module in _DOMAINS.items() for task in module.SUITE)
)
#: Tasks tagged ``benchmarking``.
BENCHMARKING = tuple(
    sorted(
        (domain, task)
        for domain, module in _DOMAINS.items()
        for task in module.SUITE.tagged("benchmarking")
    )
)


def load(domain_name, task_name, task_kwargs=None, environment_kwargs=None, visualize_reward=False):
    """Returns a ``dm_control.rl.control.Environment`` for a task, as ``dm_control.suite.load``.

    Args:
        domain_name: ``"track"`` or ``"procgen"`` (procedural tracks, a track drawn per
            episode; task options ``num_tracks``, ``split``, ``difficulty``,
            ``track_length``, ``track_width``, ``cache_size``, and no ``track``).
        task_name: ``"fixed_start"`` or ``"dynamic_start"`` (the paper's 7 discrete actions),
            ``"continuous_fixed_start"`` or ``"continuous_dynamic_start"`` (a
            ``BoundedArray`` action ``(speed, steer)`` in [-1, 1]^2).
        task_kwargs: Task options: ``track`` (shipped name, CSV path or Track), ``random``
            (seed), reward magnitudes, start jitter, ``time_limit``, ``control_timestep``.
        environment_kwargs: Passed to ``control.Environment`` (e.g. ``flat_observation``).
        visualize_reward: Accepted for dm_control compatibility; unused.

    Raises:
        ValueError: an unknown domain or task, naming the valid ones; kwargs that are not
            dicts; any task option of the wrong type or value, naming it.
    """
    del visualize_reward
    if not isinstance(domain_name, str) or domain_name not in _DOMAINS:
        raise ValueError(f"unknown domain {domain_name!r}; valid domains: {sorted(_DOMAINS)}")
    suite = _DOMAINS[domain_name].SUITE
    if not isinstance(task_name, str) or task_name not in suite:
        raise ValueError(
            f"unknown task {task_name!r} of domain {domain_name!r}; valid tasks: {sorted(suite)}"
        )
    task_kwargs = checks.mapping("task_kwargs", task_kwargs)
    if environment_kwargs is not None:
        task_kwargs["environment_kwargs"] = checks.mapping("environment_kwargs", environment_kwargs)
    try:
        return suite[task_name](**task_kwargs)
    except TypeError as e:
        raise ValueError(f"bad task_kwargs for {domain_name}/{task_name}: {e}") from None
