"""The centerline CSV format: ``# key: value`` headers, then one ``x,y`` point per row.

Apart from :mod:`mjdrive.centerline` so that the geometry reads on its own. Accepted: a header row
of column names (``x,y``, ``X;Y``, ``"x","y"``, ``x_m,y_m``, ...; with more columns the ones
named ``x`` and ``y``), ``,`` ``;`` tab or space delimiters, blank lines, comments and
spaces around cells. Anything else raises :class:`CenterlineCsvError` naming the line, which
:meth:`mjdrive.centerline.Track.from_csv` raises as a :class:`~mjdrive.centerline.TrackError`: this
module reads text into arrays and imports nothing of :mod:`mjdrive.centerline`, which builds the
track from them.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CenterlineCsvError", "parse_centerline_csv"]

_X_NAMES = ("x", "x_m", "x(m)", "x [m]", "x[m]", "x_meters", "x_metres")
_Y_NAMES = tuple("y" + n[1:] for n in _X_NAMES)


class CenterlineCsvError(ValueError):
    """A centerline CSV that holds no ``x,y`` rows of numbers (the message names the line)."""


def parse_centerline_csv(text: str, where: str) -> tuple[dict[str, str], np.ndarray]:
    """``(# key: value headers, (N, 2) points)`` of a centerline CSV's text.

    Raises:
        CenterlineCsvError: naming the file ``where``, the line and what a row must hold.
    """
    meta: dict[str, str] = {}
    rows: list[tuple[int, list[str]]] = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if line.startswith("#"):
            if ":" in line:
                key, value = line[1:].split(":", 1)
                meta[key.strip()] = value.strip()
            continue
        line = line.split("#", 1)[0].strip()  # an inline comment
        if not line:
            continue
        delimiter = "," if "," in line else (";" if ";" in line else None)
        cells = [c.strip().strip("\"'").strip() for c in line.split(delimiter)]
        rows.append((lineno, cells))
    if not rows:
        raise CenterlineCsvError(f"track file {where!r} holds no 'x,y' rows of numbers")
    columns = (0, 1)
    first_line, first = rows[0]
    if not any(_is_number(c) for c in first):  # a header row of column names
        names = [c.lower() for c in first]
        xs = [i for i, n in enumerate(names) if n in _X_NAMES]
        ys = [i for i, n in enumerate(names) if n in _Y_NAMES]
        if len(xs) == 1 and len(ys) == 1:
            columns = (xs[0], ys[0])
        elif len(names) != 2:
            raise CenterlineCsvError(
                f"track file {where!r}, line {first_line}: the header {first} names no 'x' and "
                "'y' columns; name them x and y, or keep only two columns"
            )
        rows = rows[1:]
        width = len(first)
    else:
        width = 2
    points = []
    for lineno, cells in rows:
        if len(cells) != width:
            raise CenterlineCsvError(
                f"track file {where!r}, line {lineno}: {len(cells)} cells {cells}, expected "
                f"{width}; a centerline CSV has one 'x,y' point (metres) per row"
            )
        try:
            points.append([float(cells[columns[0]]), float(cells[columns[1]])])
        except ValueError:
            raise CenterlineCsvError(
                f"track file {where!r}, line {lineno}: {cells} is not a CSV row of numbers; "
                "a centerline CSV has one 'x,y' point (metres) per row"
            ) from None
    if not points:
        raise CenterlineCsvError(
            f"track file {where!r} holds a header but no 'x,y' rows of numbers"
        )
    return meta, np.array(points, dtype=float)


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True
