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
        # rows by cell, in row order within a cell (numpy's stable sort of 16-bit keys is a radix sort, 7x
        # faster at 10,000 nodes; the same order, as both are stable)
        small = len(keys) and int(keys.max()) < 2 ** 16
        self.order = np.argsort(keys.astype(np.uint16) if small else keys, kind="stable")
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


class AirNear:
    """The transmissions on the air and where each began, so that a receiver's signal sum visits only
    those that can reach it.

    A transmission reaches only nodes within its cutoff range of its sender, at its start; the nodes
    asked about lie within ``reach_m`` of a point. Both sets of positions are snapshots the medium saw,
    and ``travel_m`` bounds how far any node has moved across the snapshots (the sum of each change's
    largest move). So a transmission whose sender lies farther than the two ranges plus the travel
    between the two snapshots contributes exactly 0 to every node asked about: skipping it leaves every
    sum, taken in start order, the same to the bit."""

    SLACK_M = 1e-6
    """Rounding of the distances compared (a few ulps of a few hundred metres), with a wide margin."""

    def __init__(self) -> None:
        self.xyz = np.zeros((0, 3))
        self.reach_m = np.zeros(0)
        self.travel_m = np.zeros(0)
        self.started = np.zeros(0, np.int64)  # start order; -1: a free slot
        self.txs: list[object] = []
        self._free: list[int] = []
        self._slot: dict[int, int] = {}
        self._count = 0

    def add(self, tx_id: int, tx: object, xyz: np.ndarray, reach_m: float, travel_m: float) -> None:
        if not self._free:  # grow by doubling
            old = len(self.started)
            grow = max(8, old)
            self.xyz = np.concatenate([self.xyz, np.zeros((grow, 3))])
            self.reach_m, self.travel_m = (np.concatenate([a, np.zeros(grow)]) for a in (self.reach_m, self.travel_m))
            self.started = np.concatenate([self.started, np.full(grow, -1, np.int64)])
            self.txs.extend([None] * grow)
            self._free = list(range(old + grow - 1, old - 1, -1))
        slot = self._free.pop()
        self._slot[tx_id] = slot
        self.xyz[slot], self.reach_m[slot], self.travel_m[slot] = xyz, reach_m, travel_m
        self.started[slot], self.txs[slot] = self._count, tx
        self._count += 1

    def remove(self, tx_id: int) -> None:
        slot = self._slot.pop(tx_id, None)
        if slot is not None:
            self.started[slot], self.txs[slot] = -1, None
            self._free.append(slot)

    def near(self, xyz: np.ndarray, reach_m: float, travel_m: float) -> list:
        """The transmissions that may reach a node within ``reach_m`` of ``xyz`` (at travel ``travel_m``),
        in start order."""
        d = np.sqrt(((self.xyz - xyz) ** 2).sum(axis=1))
        may = (self.started >= 0) & (d <= self.reach_m + reach_m + np.abs(travel_m - self.travel_m) + self.SLACK_M)
        slots = np.flatnonzero(may)
        slots = slots[np.argsort(self.started[slots])]
        return [self.txs[s] for s in slots.tolist()]
