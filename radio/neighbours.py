"""A grid of square cells over the nodes' positions: who may lie within range of a point, without a scan.

The medium asks, for every transmission, which nodes lie within the
sender's cutoff range. Scanning every node costs O(N) a frame, O(N^2) a
second when every node beacons; on a field of 10,000 robots where a beacon
reaches about fifty, nearly all of that scan finds nothing. With cells at
least as wide as the range, every node within range of a point lies in the
3 x 3 cells around it: those are the candidates, and the medium keeps the
ones the same distance test as the scan accepts, so the answer is the scan's
(tested against it). The grid is built from one positions array (nodes move
only in the physics step) and answers in row order.
"""

from __future__ import annotations

import math

import numpy as np


class CellGrid:
    def __init__(self, xy: np.ndarray, cell_m: float) -> None:
        """``xy``: (N, 2) positions by row; ``cell_m``: the cell side, at least the largest query radius."""
        self.cell_m = cell_m
        cells = np.floor(xy / cell_m).astype(np.int64)
        self.origin = cells.min(axis=0) - 1 if len(cells) else np.zeros(2, np.int64)
        cells -= self.origin  # every cell index >= 1, so a query's neighbour cells are >= 0
        self.rows_per_column = int(cells[:, 1].max()) + 2 if len(cells) else 1
        keys = cells[:, 0] * self.rows_per_column + cells[:, 1]
        self.order = np.argsort(keys, kind="stable")  # rows by cell, in row order within a cell
        self.sorted_keys = keys[self.order]

    def candidates(self, x: float, y: float) -> np.ndarray:
        """Rows in the 3 x 3 cells around (x, y), ascending: a superset of those within ``cell_m``."""
        i = math.floor(x / self.cell_m) - int(self.origin[0])
        j = math.floor(y / self.cell_m) - int(self.origin[1])
        per = self.rows_per_column
        lo = np.array([(i + di) * per + max(j - 1, 0) for di in (-1, 0, 1)])
        hi = np.array([(i + di) * per + min(j + 1, per - 1) for di in (-1, 0, 1)])
        start = np.searchsorted(self.sorted_keys, lo, "left")
        end = np.searchsorted(self.sorted_keys, hi, "right")
        rows = np.concatenate([self.order[a:b] for a, b in zip(start.tolist(), end.tolist(), strict=True)])
        rows.sort()
        return rows
