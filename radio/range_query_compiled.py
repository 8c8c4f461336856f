"""The medium's range query on the cell grid (``Medium._rows_in_range``), compiled.

On the 10,000-robot field every beacon asks which nodes lie within its
sender's cutoff range: the 3 x 3 cells around the sender
(``CellGrid.candidates``), their distances (``medium.distances_m``) and the
range test, some fifteen numpy calls on about a hundred candidates, 80 us a
transmission (an eighth of the field's wall time). This loop does the same
work in one call: the same cells, the same candidates, and each distance
with ``distances_m``'s operations in its order (three differences squared,
summed left to right, a square root), the kept rows then sorted (the numpy
query sorts the candidates, about four times as many, before the test), so
rows and distances are the numpy query's, to the bit (tested). Compiled on first use
and cached, as the other kernels are.
"""

from __future__ import annotations

import math

import numpy as np

from radio.neighbours import CellGrid

enabled = True
"""Whether the medium's grid query runs compiled; benchmarks turn it off."""

_compiled = False


def _in_range(order: np.ndarray, sorted_keys: np.ndarray, origin_x: int, origin_y: int, per: int, cell_m: float,
              where: np.ndarray, ids: np.ndarray, source: int, sx: float, sy: float, sz: float,
              cutoff_m: float) -> tuple[np.ndarray, np.ndarray]:
    i = math.floor(sx / cell_m) - origin_x
    j = math.floor(sy / cell_m) - origin_y
    low, high = max(j - 1, 0), min(j + 1, per - 1)
    starts, ends = np.empty(3, np.int64), np.empty(3, np.int64)
    total = 0
    for k in range(3):
        column = (i + k - 1) * per
        starts[k] = np.searchsorted(sorted_keys, column + low, side="left")
        ends[k] = np.searchsorted(sorted_keys, column + high, side="right")
        total += ends[k] - starts[k]
    kept, distances = np.empty(total, np.int64), np.empty(total)
    m = 0
    for k in range(3):  # the range test on the candidates in cell order, then the kept ones put in row order
        for q in range(starts[k], ends[k]):
            row = order[q]
            dx, dy, dz = where[row, 0] - sx, where[row, 1] - sy, where[row, 2] - sz
            d = math.sqrt(dx * dx + dy * dy + dz * dz)
            if d <= cutoff_m and ids[row] != source:
                kept[m], distances[m] = row, d
                m += 1
    by_row = np.argsort(kept[:m])
    return kept[:m][by_row], distances[:m][by_row]


def _compile() -> None:
    global _in_range, _compiled
    from numba import njit

    _in_range = njit(cache=True)(_in_range)
    _compiled = True


def rows_in_range(grid: CellGrid, where: np.ndarray, ids: np.ndarray, source: int,
                  at: tuple[float, float, float], cutoff_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows (ascending) of the nodes other than ``source`` (a node id; ``ids``: node ids by row) within
    ``cutoff_m`` of the point ``at``, and their distances (m). ``grid`` is the cell grid of ``where``."""
    if not _compiled:
        _compile()
    return _in_range(grid.order, grid.sorted_keys, int(grid.origin[0]), int(grid.origin[1]), grid.rows_per_column,
                     grid.cell_m, where, ids, source, *at, cutoff_m)


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first transmission."""
    where = np.array([[0.0, 0.0, 0.05], [1.0, 0.0, 0.05]])
    rows_in_range(CellGrid(where[:, :2], 2.0), where, np.arange(2, dtype=np.int64), 0, (0.0, 0.0, 0.05), 2.0)
