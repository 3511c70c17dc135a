"""``mjdrive-reproduce``: the fixed-vs-dynamic study over seeds, tracks and machines.

One module per concern: :mod:`.presets` (study configs: the study fields and the trainer
overrides, named presets), :mod:`.cli` (the command) and :mod:`.options` (its parser),
:mod:`.launch` (planning the runs, their config files, the local backend), :mod:`.ray_backend`
(the Ray backend), :mod:`.summary` (the numbers of one run), :mod:`.statistics` (rliable
aggregates and their figures), :mod:`.generalization`, :mod:`.aggregate` (a track's summary)
and :mod:`.report` (the Markdown report from ``templates/RESULTS.md``; its tables in
:mod:`.report_tables`, its template and optional sections in :mod:`.report_sections`).
"""

from mjdrive.train.study.cli import main
from mjdrive.train.study.presets import PRESETS, StudyConfig, preset

__all__ = ["main", "PRESETS", "StudyConfig", "preset"]
