"""griffe extension for the API pages (mkdocs.yml): a config field declared as
``lr: float = opt(3e-4, "Adam learning rate ...")`` (mjdrive.train.config.learner_groups) is shown
as ``lr: float = 0.0003`` with the help text as its docstring.

The help text lives in the field's metadata, where the CLI reads it at run time; this reads
the same text statically, from the call in the class body, for the docs.
"""

from __future__ import annotations

import ast
from typing import Any

from griffe import Attribute, Docstring, Extension


class ConfigFieldDocs(Extension):
    """Docstring and value of each ``opt(default, help, ...)`` attribute."""

    def on_attribute_instance(self, *, node: Any, attr: Attribute, **kwargs: Any) -> None:
        value = getattr(node, "value", None)
        if not (
            isinstance(value, ast.Call)
            and isinstance(value.func, ast.Name)
            and value.func.id == "opt"
            and len(value.args) >= 2
        ):
            return
        try:
            text = ast.literal_eval(value.args[1])
        except ValueError:
            return
        if isinstance(text, str) and attr.docstring is None:
            attr.docstring = Docstring(text, parent=attr, lineno=value.args[1].lineno)
            attr.value = ast.unparse(value.args[0])
