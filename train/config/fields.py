"""How a field of :class:`~mjdrive.train.config.TrainConfig` is declared and checked:
:func:`opt` and :class:`ConfigGroup`, the base of every group.

A field is declared with :func:`opt`: its default, its help text (the ``--flag``'s help in
``mjdrive-train --help`` and the field's entry in the docs) and the checks every group runs
on its fields (the type of the default, the ``choices``, an integer ``minimum``). A group's
:meth:`~ConfigGroup.validate` runs those, then the checks that relate the group's fields to
each other; the checks across groups are :meth:`TrainConfig.validate
<mjdrive.train.config.TrainConfig.validate>`'s.

The groups themselves: :mod:`.run_groups` (the run folder, the loop and machine, the
environment, stopping, evaluation) and :mod:`.learner_groups` (the Q-network, the DQN target,
replay, exploration, fine-tuning, the speed switches).
"""

from __future__ import annotations

import copy
import dataclasses
import functools
from typing import Any, ClassVar

__all__ = ["opt", "field_default", "coerce", "ConfigGroup"]


def opt(
    default: Any, help: str, *, choices: tuple[str, ...] = (), minimum: int | None = None
) -> Any:
    """A config field: ``dataclasses.field`` with its help text and checks in ``metadata``.

    Args:
        default: the default value; a dict or list is copied for each instance.
        help: what the field does, in sentences: the ``--flag``'s help and the docs' entry.
        choices: the names the field takes (checked by :meth:`ConfigGroup.validate`).
        minimum: an integer field's lowest value (1: a positive count, 0: a count >= 0).
    """
    metadata = {"help": help, "choices": tuple(choices), "minimum": minimum}
    if isinstance(default, (dict, list)):
        factory = functools.partial(copy.deepcopy, default)
        return dataclasses.field(default_factory=factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def field_default(f: dataclasses.Field) -> Any:
    """The default value of dataclass field ``f`` (a fresh one for a factory)."""
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return f.default


def coerce(name: str, value: Any, default: Any) -> Any:
    """``value`` (e.g. from JSON) as the type of the field's ``default``, or a ValueError
    naming the field and the type it needs (an int is taken for a float, a list for a
    tuple)."""

    def bad(kind: str) -> ValueError:
        return ValueError(f"config field '{name}'={value!r} must be {kind}")

    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise bad("true or false")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad("an integer")
        return value
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad("a number")
        return float(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise bad("a string")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        ):
            raise bad("a list of integers, e.g. [256, 256]")
        return tuple(value)
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise bad("a JSON object (dict), e.g. '{}'")
        return value
    return value


class ConfigGroup:
    """What every group shares: the checks driven by each field's :func:`opt` metadata."""

    #: The group's heading in ``mjdrive-train --help`` and the docs.
    title: ClassVar[str] = ""

    def validate(self) -> None:
        """Check this group's fields; raise ValueError naming the field and the fix."""
        self._check_declared(type(self))

    def _bad(self, name: str, why: str) -> None:
        """Raise the ValueError of field ``name``: its value and ``why`` (with the fix)."""
        raise ValueError(f"config field '{name}'={getattr(self, name)!r} {why}")

    def _check_declared(self, group: type) -> None:
        """The type, ``choices`` and ``minimum`` of every field that ``group`` declares."""
        for f in dataclasses.fields(group):
            value = getattr(self, f.name)
            coerce(f.name, value, field_default(f))
            choices = f.metadata.get("choices")
            if choices and value not in choices:
                flag = "--" + f.name.replace("_", "-")
                self._bad(
                    f.name, f"is unknown; use one of {list(choices)} ({flag} {'|'.join(choices)})"
                )
            minimum = f.metadata.get("minimum")
            if minimum is not None and value < minimum:
                self._bad(
                    f.name,
                    "must be a positive integer" if minimum == 1 else "must be an integer >= 0",
                )
