"""The training configuration: :class:`TrainConfig`, its groups, and the ``mjdrive-train``
command line generated from them.

- :mod:`.fields`: :func:`opt` (a field with its help text and checks) and the groups' base.
- :mod:`.run_groups` (run folder, loop, environment, stopping, evaluation) and
  :mod:`.learner_groups` (network, DQN target, replay, exploration, fine-tuning, speed
  switches): the groups of fields by concern, each a dataclass that declares its fields with
  their help text and checks its own values.
- :mod:`.train_config`: :class:`TrainConfig`, the groups combined into one flat dataclass
  (``cfg.lr``; a flat ``config.json``), the checks across groups, and the loading of saved
  configs (:data:`BEFORE_FIELD` for the fields an old config.json lacks).
- :mod:`.flags`: the argparse CLI, one ``--field-name`` per field, from the fields' metadata.
"""

from mjdrive.train.config.fields import opt
from mjdrive.train.config.flags import (
    add_field_options,
    build_parser,
    field_docs,
    options_table,
    parse_args,
)
from mjdrive.train.config.train_config import (
    BEFORE_FIELD,
    GROUPS,
    TrainConfig,
    check_fields,
    read_config_file,
)

__all__ = [
    "TrainConfig",
    "GROUPS",
    "opt",
    "field_docs",
    "build_parser",
    "add_field_options",
    "options_table",
    "parse_args",
    "read_config_file",
    "check_fields",
    "BEFORE_FIELD",
]
