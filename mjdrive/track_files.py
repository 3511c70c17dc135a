"""A track's centerline CSV on disk: :meth:`mjdrive.centerline.Track.save_csv` and
:meth:`~mjdrive.centerline.Track.from_csv`.

:mod:`mjdrive.track_csv` parses the text; this module reads and writes the file and turns its
``# key: value`` headers into the track's parameters, each failure a
:class:`~mjdrive.track_validation.TrackError` naming the file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from mjdrive.track_csv import CenterlineCsvError, parse_centerline_csv
from mjdrive.track_validation import (
    DEFAULT_CHECKPOINT_SPACING,
    DEFAULT_WALL_THICKNESS,
    DEFAULT_WIDTH,
    TrackError,
)

if TYPE_CHECKING:
    from mjdrive.centerline import Track


def write_csv(track: Track, path: str | os.PathLike) -> None:
    """:meth:`mjdrive.centerline.Track.save_csv`."""
    header = [
        f"name: {track.name}",
        f"width: {track.width!r}",
        f"goal_s: {track.goal_s!r}",
        f"checkpoint_spacing: {track.checkpoint_spacing!r}",
        f"wall_thickness: {track.wall_thickness!r}",
        "columns: x,y (metres; closed loop; row 0 is the fixed start)",
    ]
    rows = [f"{float(x)!r},{float(y)!r}" for x, y in track.centerline]
    text = "".join(f"# {h}\n" for h in header) + "\n".join(rows) + "\n"
    Path(path).write_text(text, encoding="utf-8")


def read_csv(path: Path) -> tuple[dict, np.ndarray, float | None]:
    """``(parameters, (N, 2) points, goal_s or None)`` of the centerline CSV at ``path``.

    ``parameters``: ``width``, ``checkpoint_spacing``, ``wall_thickness`` (the defaults where
    a header is absent) and ``name`` (``None`` where absent).

    Raises:
        TrackError: no such file, not readable text, no ``x,y`` rows of numbers, or a header
            value that is not a number.
    """
    if not path.is_file():
        raise TrackError(f"track file {str(path)!r} does not exist")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (UnicodeDecodeError, OSError) as e:
        raise TrackError(f"track file {str(path)!r} is not a readable text CSV: {e}") from None
    try:
        meta, points = parse_centerline_csv(text, str(path))
    except CenterlineCsvError as e:
        raise TrackError(str(e)) from None
    try:
        params = {
            "width": float(meta.get("width", DEFAULT_WIDTH)),
            "checkpoint_spacing": float(meta.get("checkpoint_spacing", DEFAULT_CHECKPOINT_SPACING)),
            "wall_thickness": float(meta.get("wall_thickness", DEFAULT_WALL_THICKNESS)),
            "name": meta.get("name"),
        }
        goal_s = float(meta["goal_s"]) if "goal_s" in meta else None
    except ValueError as e:
        raise TrackError(f"track file {str(path)!r} has a bad header value: {e}") from None
    return params, points, goal_s


def checked_goal(path: Path, goal_s: float, length: float) -> float:
    """The ``goal_s`` header of the file at ``path`` for a loop of ``length`` m.

    Raises:
        TrackError: ``goal_s`` is outside ``(0, length]``.
    """
    # a goal a rounding error past the loop is the full lap (goal_s = length): files
    # written before save_csv kept every digit rounded the points to 0.1 mm
    tolerance = 1e-6 + 1e-4 * length
    if not (0 < goal_s <= length + tolerance):
        raise TrackError(
            f"track file {str(path)!r}: goal_s={goal_s!r} m is outside (0, "
            f"{length!r}], the loop length of its points; fix the goal_s header "
            "or drop it for a full lap"
        )
    return min(goal_s, length)
