"""The ``mjdrive-train`` command line, generated from the fields of
:class:`~mjdrive.train.config.TrainConfig`.

Every field becomes ``--field-name`` (underscores to dashes) with the help text of its
:func:`~mjdrive.train.config.fields.opt` declaration, under the heading of its group;
booleans take ``--flag`` / ``--no-flag``, tuples take several values, dicts take a JSON
object, the others the type of their default. Nothing is read from source files: the text is
in the fields' metadata.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from typing import Any

from mjdrive.train.config.fields import field_default
from mjdrive.train.config.run_groups import MJDRIVE_TASK_FIELDS
from mjdrive.train.config.train_config import (
    BEFORE_FIELD,
    GROUPS,
    TrainConfig,
    read_config_file,
)

__all__ = ["field_docs", "build_parser", "add_field_options", "parse_args", "options_table"]


def field_docs(cls: type = TrainConfig) -> dict[str, str]:
    """``{field: help text}`` of the dataclass ``cls`` (a group or :class:`TrainConfig`)."""
    return {f.name: f.metadata.get("help", "") for f in dataclasses.fields(cls)}


def _json_dict(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise argparse.ArgumentTypeError(f"not valid JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"must be a JSON object like '{{}}': {text!r}")
    return value


def build_parser(prog: str = "mjdrive-train") -> argparse.ArgumentParser:
    """argparse parser with one option per :class:`TrainConfig` field, plus ``--resume``
    and ``--config``.

    Option defaults are ``argparse.SUPPRESS`` so that :func:`parse_args` can tell which
    options were given explicitly (those override a resumed run's saved config).
    """
    parser = argparse.ArgumentParser(
        prog=prog,
        description="Train the mjdrive DQN (paper eq. 1, 9; fixed or dynamic start).",
        argument_default=argparse.SUPPRESS,
    )
    parser.add_argument(
        "--resume",
        metavar="RUN_DIR",
        help="continue the run in RUN_DIR (its config.json + checkpoint.pt); options given "
        "here override the saved config, e.g. a larger --max-episodes",
    )
    parser.add_argument(
        "--config",
        metavar="FILE",
        help="start from this JSON object of config fields (a run's config.json, or any "
        'subset, e.g. {"lr": 0.0003}); options given here override it, and it overrides '
        "the saved config of --resume",
    )
    add_field_options(parser, grouped=True)
    return parser


def add_field_options(
    parser: Any,
    exclude: tuple[str, ...] = (),
    *,
    grouped: bool = False,
) -> None:
    """Add ``--field-name`` for every :class:`TrainConfig` field not in ``exclude``.

    Args:
        parser: built with ``argument_default=argparse.SUPPRESS``, so that only the options
            given on the command line appear in the parsed namespace (or a group of one).
        exclude: field names to leave out.
        grouped: one argument group per config group, headed by its title (``parser`` must
            then be a parser, not a group).
    """
    for group in GROUPS:
        target = parser
        if grouped:
            assert isinstance(parser, argparse.ArgumentParser)
            target = parser.add_argument_group(f"{group.title} ({group.__name__})")
        for f in dataclasses.fields(group):
            if f.name not in exclude:
                _add_option(target, f)


def _add_option(target: Any, f: dataclasses.Field) -> None:
    """Add the option of field ``f`` to ``target`` (a parser or an argument group)."""
    opt = "--" + f.name.replace("_", "-")
    default = field_default(f)
    helptext = (f.metadata["help"] + f" (default: {_fmt(default)})").replace("%", "%%")
    if isinstance(default, bool):
        target.add_argument(opt, action=argparse.BooleanOptionalAction, help=helptext)
    elif isinstance(default, tuple):
        target.add_argument(opt, type=int, nargs="+", metavar="W", help=helptext)
    elif isinstance(default, dict):
        target.add_argument(opt, type=_json_dict, metavar="JSON", help=helptext)
    else:
        target.add_argument(opt, type=type(default), help=helptext)


def _fmt(v: Any) -> str:
    if isinstance(v, dict):
        return json.dumps(v)
    if isinstance(v, tuple):
        return " ".join(map(str, v))
    return repr(v) if isinstance(v, str) else str(v)


def options_table() -> str:
    """The Markdown table of every option, one section per group (docs/TRAINING.md,
    "Configuration", holds its output: ``python -m mjdrive.train.config``)."""
    lines = []
    for group in GROUPS:
        lines += [f"**{group.title}** (`{group.__name__}`)", ""]
        lines += ["| option | default | meaning |", "| --- | --- | --- |"]
        for f in dataclasses.fields(group):
            opt = "--" + f.name.replace("_", "-")
            text = f.metadata["help"].replace("|", "\\|")
            lines.append(f"| `{opt}` | `{_fmt(field_default(f))}` | {text} |")
        lines.append("")
    return "\n".join(lines)


def parse_args(argv: list[str] | None = None) -> tuple[TrainConfig, str | None, set[str]]:
    """Parse the command line.

    Precedence, lowest first: the defaults, the saved config of ``--resume``, the
    ``--config`` file, the options given.

    Returns:
        ``(config, resume_dir, explicitly_given_field_names)``; the given names include
        those of the ``--config`` file.

    Raises:
        ValueError: a bad value (:meth:`TrainConfig.validate`), a bad ``--config`` file or
            ``--resume`` folder, or an option of the mjdrive task given beside ``--env-id``.
    """
    ns = vars(build_parser().parse_args(argv))
    resume = ns.pop("resume", None)
    config_file = ns.pop("config", None)
    if "hidden" in ns:
        ns["hidden"] = tuple(ns["hidden"])
    given = read_config_file(config_file) if config_file else {}
    given.update(ns)
    fields: dict = {}
    if resume:
        path = os.path.join(resume, "config.json")
        if not os.path.isfile(path):
            raise ValueError(
                f"--resume {resume}: {path} not found; pass a run folder written "
                "by mjdrive-train (runs/<name>)"
            )
        with open(path, encoding="utf-8") as f:
            fields = {**BEFORE_FIELD, **json.load(f)}
    fields.update(given)
    cfg = TrainConfig.from_dict(fields)
    if resume:  # resume in place even if the folder was moved or renamed
        cfg.runs_dir = os.path.dirname(os.path.normpath(resume)) or "."
        cfg.name = os.path.basename(os.path.normpath(resume))
    cfg.validate()
    task_given = [n for n in MJDRIVE_TASK_FIELDS if n in given]
    if cfg.env_id and task_given:  # given with its default value, which validate cannot see
        flag = "--" + task_given[0].replace("_", "-")
        raise ValueError(
            f"{flag} is an option of the mjdrive task, which --env-id {cfg.env_id} replaces: "
            f"drop {flag} (or drop --env-id to train on the mjdrive task)"
        )
    return cfg, resume, set(given)
