"""Where in a wall-pool cell the car cannot touch a wall: one bit per sub-cell.

:func:`mjdrive.suite.physics.control_step` reads MuJoCo's contact list after every physics
sub-step to learn whether the car touched a wall, and that read (a contact list and its
geom array, built per call) costs more than the rest of the sub-step's Python. A contact
with a wall needs the wall's footprint within the car's reach of the car's origin (its
farthest geom's bounding sphere and both margins: the reach by which
:class:`mjdrive.suite.walls.WallGrid` picks the contact slots, computed by
:func:`mjdrive.suite.wall_model.build`). So where the origin is farther than that from every
wall, no contact of that sub-step can involve a wall, and the read can be skipped with the
same answer: :meth:`mjdrive.suite.walls.WallPool.follow`, which reads the origin before each
collision anyway, looks the point up here.

Each cell of the pool's grid is cut into :data:`SUB` x :data:`SUB` sub-cells; a sub-cell is
*clear* when its centre is farther than the reach plus the sub-cell's half diagonal (and a
millimetre) from every wall the cell's contact slots hold (every wall within the reach of
any point of the cell; the others are farther). Bit ``col + (SUB + 1) * row`` of a cell's
mask is set for a clear sub-cell; the bits of the column ``SUB`` and the rows past the last
stay clear of it, so a point that rounds onto the cell's far edge reads "may touch".
"""

from __future__ import annotations

import math

import numpy as np

#: Sub-cells per cell edge.
SUB = 8
#: Bits per row of a mask (one more than the sub-cells, always unset).
STRIDE = SUB + 1


def clear_mask(walls, rows: np.ndarray, x0: float, y0: float, cell: float, reach: float) -> int:
    """The mask of the cell whose lower corner is ``(x0, y0)``.

    Args:
        walls: The track's :class:`mjdrive.suite.walls.FullWalls`.
        rows: The wall rows within the reach of some point of the cell (the cell's
            contact walls, before any truncation to the slot count).
        x0, y0: The cell's lower corner (m).
        cell: The cell's edge (m).
        reach: The car's reach (m): a wall farther than this from the car's origin cannot
            touch it.
    """
    size = cell / SUB
    grid_col, grid_row = np.meshgrid(np.arange(SUB), np.arange(SUB))
    col, row = grid_col.ravel(), grid_row.ravel()
    clear = np.ones(SUB * SUB, dtype=bool)
    if len(rows):
        cx = np.repeat(x0 + (col + 0.5) * size, len(rows))
        cy = np.repeat(y0 + (row + 0.5) * size, len(rows))
        d = walls.distance_rows(cx, cy, np.tile(rows, SUB * SUB)).reshape(SUB * SUB, -1)
        clear = d.min(axis=1) > reach + size * math.sqrt(0.5) + 1e-3
    return sum(1 << int(c + STRIDE * r) for c, r in zip(col[clear], row[clear], strict=True))
