"""The shared medium: who hears each transmission, at what power, and whether it survives.

A transmission occupies the air for its PPDU's duration. At its start the
medium computes the received power at every node (positions frozen for the
frame's few milliseconds): path loss, static link shadowing, per-board
offsets, optional fading. A receiver that is idle locks onto a frame whose
SINR at that moment exceeds the sync threshold; later frames only interfere
(no capture, unless enabled). While locked, the SINR is integrated piecewise:
each change of the interference closes a segment, whose bits (after the
preamble) succeed with (1 - BER(SINR))^bits. At the frame's end one uniform
draw decides its fate.

Fates on the air at a receiver (``received`` is decided by the network once
the frame has arrived intact): ``noise`` (failed without significant
interference, or too weak to sync); ``collision`` (failed, or could not
sync, with interference raising the floor by 1 dB or more); ``busy`` (the
receiver was transmitting, half duplex, or already locked onto another
frame). Signals under ``cutoff_dbm`` are ignored and not recorded.

The receivers of a transmission are found by range first: a node farther
than ``cutoff_range_m`` (where the path loss alone, without shadowing, board
offsets or fading, brings the sender's power down to ``cutoff_dbm``) is
never considered; within it, the received power after shadowing decides.
So a link that shadowing lifts above the cutoff from beyond that range is
ignored: a signal at least ``cutoff_dbm`` weak on the median, about 15 dB
under the noise floor. With ``use_position_table`` the range query is one
numpy distance computation over every node, instead of a Python call per
node; the per-receiver work is then proportional to the nodes in range, not
to all nodes.

The transmissions on the air are the columns of an on-air matrix (a row per
node, the power it receives of each), and each node keeps a list of those
that reach it, in start order. Where ``radio.air_compiled`` gives numpy's
floats on this machine (checked once), the received powers, signal sums
(over the lists), SINR segments, BER and fates run as compiled loops; otherwise
(or with ``air_compiled.enabled`` off, or the ``cc2420`` error model) the
numpy path below does the same arithmetic. The two are tested equal bit for
bit.

Simplifications: the sync decision is taken at the frame's first bit, not at
the end of the preamble; RSSI is the frame's received power rounded to 1 dBm
(the CC2420 averages 8 symbols); the recorded SINR of a frame a receiver
locked onto is its lowest over the frame; antennas are isotropic; no multipath beyond
the optional fading term.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import simpy

from radio import air_compiled, phy, range_query_compiled
from radio.config import RadioConfig
from radio.links import Shadowing
from radio.neighbours import AirNear, CellGrid

INTERFERENCE_FLOOR_FACTOR = 10 ** (1 / 10) - 1  # interference that lifts the floor by 1 dB
PREAMBLE_S = phy.PREAMBLE_BYTES * phy.BYTE_S
BIT_S = 1.0 / phy.BIT_RATE_BPS


def distances_m(positions: np.ndarray, x: float, y: float, z: float) -> np.ndarray:
    return np.sqrt((positions[:, 0] - x) ** 2 + (positions[:, 1] - y) ** 2 + (positions[:, 2] - z) ** 2)


@dataclass
class Frame:
    frame_id: int
    source: int
    destination: int
    payload: bytes
    kind: str = "data"  # or "ack"
    seq: int = 0
    attempt: int = 0

    @property
    def psdu(self) -> int:
        if self.kind == "ack":
            return phy.ACK_PSDU_BYTES
        return phy.psdu_bytes(len(self.payload))


@dataclass
class Transmission:
    tx_id: int
    frame: Frame
    start_s: float
    end_s: float
    rows: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    """Receiver rows whose power is at least the cutoff, in the order nodes were added."""
    power_mw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Received power at each of ``rows``."""
    dense_mw: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """Received power at every row (0 where not heard), for the signal sums: a view of its column of the
    medium's on-air matrix while on the air."""
    slot: int = -1
    """Its column of the on-air matrix (``Medium._air_mw``)."""
    near: tuple[np.ndarray, float, float] | None = None
    """Where its sender stood, its cutoff range and the travel then (``radio.neighbours.AirNear``): the
    receivers' signal sums visit only the transmissions that can reach them. None: visit all."""


@dataclass
class Node:
    position: Callable[[], tuple[float, float, float]]
    tx_power_dbm: float
    tx_gain_db: float = 0.0
    """Antenna and board gain on transmit (``RadioConfig.tx_gain_db``)."""
    rx_gain_db: float = 0.0
    """On receive: added to every signal the node hears, not to its noise."""


LINK_ROWS_MAX = 2048
"""Up to this many nodes, each sender's shadowing to every node is drawn once and kept (32 MB at most);
beyond it each transmission draws its links again (the same values; at 10,000 nodes the table would take
800 MB)."""

GRID_MIN_NODES = 1000
"""From this many nodes a transmission's receivers come from a cell grid (bench/scale.py measures both)."""

LINK_MARGIN_M = 2.0
"""Beyond LINK_ROWS_MAX nodes, a sender keeps its links this far beyond its cutoff range (on a field the
neighbours change a little between two beacons, and more slowly than that by this margin)."""

LOSSES = ("busy", "collision", "noise")
"""Fates on the air at a frame's start (``radio.air_compiled``'s codes 1, 2 and 3)."""

AIR_NEAR_MIN = 16
"""From this many transmissions on the air, a signal sum first picks those whose sender is close enough."""

ROW_FIELDS = {"transmitting": bool, "locked_tx": np.int64, "power_mw": float, "last_s": float, "start_s": float,
              "psdu": np.int64, "log_success": float, "interfered": bool, "min_sinr": float}
"""Each node's reception state, a row per node: the frame it is locked onto (-1: none), that frame's power
and start, the end of the last SINR segment accounted, the log of its success so far, whether interference
lifted the floor, and the lowest SINR seen."""


class Medium:
    air_kernels: ClassVar[bool] = True
    """Whether this medium may run ``radio.air_compiled``'s kernels (the reference medium never does, and so
    does not load numba to check them)."""

    def __init__(self, env: simpy.Environment, config: RadioConfig, shadowing: Shadowing,
                 errors: np.random.Generator, fading: np.random.Generator,
                 on_fate: Callable[[Frame, int, str, float, float], None],
                 on_frame: Callable[[int, Frame, float, float], None],
                 on_fates: Callable[[Frame, np.ndarray, str], None] | None = None,
                 on_frames: Callable[[Frame, np.ndarray, np.ndarray, np.ndarray], None] | None = None) -> None:
        """``on_fate(frame, receiver, fate, rssi_dbm, sinr_db)`` records a frame lost on the air;
        ``on_frame(receiver, frame, rssi_dbm, sinr_db)`` hands over a frame that arrived intact;
        ``on_fates(frame, rows, fate)``, if given, counts many losses at once (``rows``: the receivers'
        rows, see ``row_of``): then ``on_fate`` is called only while ``ordered`` is true (when every loss
        must be logged, in order);
        ``on_frames(frame, rows, rssi_dbm, sinr_db)``, if given, takes the frames that arrived intact at
        many receivers at once (in order; RSSI as an int array, SINR as a float array), while ``ordered``
        is false."""
        self.env, self.config, self.shadowing = env, config, shadowing
        self.errors, self.fading = errors, fading
        self.on_fate, self.on_frame, self.on_fates, self.on_frames = on_fate, on_frame, on_fates, on_frames
        self.ordered = on_fates is None
        self.nodes: dict[int, Node] = {}
        self.noise_mw = float(phy.db_to_mw(phy.thermal_noise_dbm(config.noise_figure_db)))
        self.cutoff_mw = float(phy.db_to_mw(config.cutoff_dbm))
        self._next_tx = 0
        self.active: dict[int, Transmission] = {}
        self._order: list[int] = []  # node ids in the order they were added; row k is the k-th
        self.row_of: dict[int, int] = {}
        self._table_ids: set[int] = set()
        self._position_table: Callable[[], np.ndarray] | None = None
        self._arrays = (np.zeros(0, np.int64), np.zeros(0, bool), False, False)
        self._identity = True  # whether node k is row k (then the position table's rows are the medium's)
        self.rows = {name: np.zeros(0, kind) for name, kind in ROW_FIELDS.items()}
        self._link_rows: dict[int, np.ndarray] = {}
        self._near_links: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._rx_gains: tuple[np.ndarray, float, bool] = (np.zeros(0), 0.0, False)
        self._positions: tuple[np.ndarray | None, np.ndarray] = (None, np.zeros((0, 3)))
        self._grid: tuple[np.ndarray, CellGrid] | None = None
        self._max_range: tuple[int, float] = (0, 0.0)  # (nodes, the largest cutoff range among them)
        self._cutoff_ranges: dict[int, tuple[int, float]] = {}  # source -> (nodes, its cutoff range then)
        self.grid_min_nodes: int | None = GRID_MIN_NODES
        """From this many nodes, the receivers in range come from a cell grid (``radio.neighbours``) instead
        of a scan of every node (None: always the scan); the same rows either way."""
        self._air = AirNear()
        self._air_mw = np.zeros((8, 0))
        """The on-air matrix: a row per node, a column per transmission on the air (``Transmission.slot``),
        the power each node receives of each; a free column is all zeros. The numpy path's signal sums read it
        (``Transmission.dense_mw``; the compiled path's read ``_heard``); it is kept either way, so that either
        path can take over at any moment (tested). The compiled MAC loop neither reads nor writes it."""
        self._free_slots: list[int] = []
        self._heard = (np.zeros(8, np.int64), np.zeros((8, 4), np.int64), np.zeros((8, 4)))
        """Each row's list of the transmissions on the air that reach it, in start order: how many, their ids
        and powers. The compiled kernels sum these (the matrix's row without its zeros, in the same order: the
        same sums) instead of reading a row of the on-air matrix, 8 MB on the field."""
        self.compiled = (self.air_kernels and air_compiled.enabled and config.error_model == "oqpsk"
                         and air_compiled.equals_numpy())
        """Whether the signal sums, SINR segments and fates run compiled (``radio.air_compiled``: the same
        floats); then every sum visits every transmission on the air, and ``AirNear`` is not kept."""
        self._travel_m = 0.0
        self._tracked = True  # every position so far came from the table (so _travel_m bounds every move)

    def add_node(self, node_id: int, position: Callable[[], tuple[float, float, float]], tx_power_dbm: float,
                 in_table: bool = False, tx_gain_db: float = 0.0, rx_gain_db: float = 0.0) -> None:
        """``in_table``: the node's position is also row ``node_id`` of the position table (see below)."""
        if node_id in self.nodes:
            raise ValueError(f"radio node {node_id} exists already")
        self.nodes[node_id] = Node(position, tx_power_dbm, tx_gain_db, rx_gain_db)
        self.row_of[node_id] = len(self._order)
        self._order.append(node_id)
        if in_table:
            self._table_ids.add(node_id)
        self._add_row(node_id)

    def _add_row(self, node_id: int) -> None:
        """Reception state for a new node (``ReferenceMedium`` keeps its own)."""
        nodes = len(self._order)
        if nodes > len(self._air_mw):  # grow by doubling; a new node's row is zero: it hears no frame on the air
            self._resize_air(2 * len(self._air_mw), self._air_mw.shape[1])
        for tx in self.active.values():  # a node added while frames are on the air does not hear them
            tx.dense_mw = self._air_mw[:nodes, tx.slot]
        if len(self._order) > len(self.rows["locked_tx"]):  # grow by doubling
            grown = {name: np.zeros(max(8, 2 * len(a)), a.dtype) for name, a in self.rows.items()}
            for name, a in self.rows.items():
                grown[name][:len(a)] = a
            grown["locked_tx"][len(self.rows["locked_tx"]):] = -1
            grown["min_sinr"][len(self.rows["min_sinr"]):] = math.inf
            self.rows = grown
        if len(self._order) > len(self._heard[0]):  # a new row hears nothing on the air
            self._heard = tuple(np.concatenate([a, np.zeros_like(a)]) for a in self._heard)

    def _room_to_hear(self, rows: np.ndarray) -> None:
        """Room in the lists of ``rows`` for one more transmission (the lists' width doubled where one is full)."""
        count, ids, powers = self._heard
        if len(rows) and count[rows].max() >= ids.shape[1]:
            width = 2 * ids.shape[1]
            grown_ids, grown_powers = np.zeros((len(count), width), np.int64), np.zeros((len(count), width))
            grown_ids[:, :ids.shape[1]], grown_powers[:, :ids.shape[1]] = ids, powers
            self._heard = (count, grown_ids, grown_powers)

    # --- the on-air matrix --------------------------------------------------------
    def _resize_air(self, nodes: int, slots: int) -> None:
        old = self._air_mw
        grown = np.zeros((nodes, slots))
        grown[:len(old), :old.shape[1]] = old
        self._air_mw = grown
        self._free_slots = sorted(set(self._free_slots) | set(range(old.shape[1], slots)), reverse=True)
        for tx in self.active.values():
            tx.dense_mw = grown[:len(self._order), tx.slot]

    def _take_slot(self, tx: Transmission) -> None:
        """A free column of the on-air matrix for ``tx`` (``tx.dense_mw`` becomes a view of it)."""
        if not self._free_slots:
            self._resize_air(len(self._air_mw), max(8, 2 * self._air_mw.shape[1]))
        tx.slot = self._free_slots.pop()
        tx.dense_mw = self._air_mw[:len(self._order), tx.slot]

    def _off_air(self, tx: Transmission) -> None:
        del self.active[tx.tx_id]
        self._air_mw[tx.rows, tx.slot] = 0.0  # a free column is all zeros
        self._free_slots.append(tx.slot)

    def use_position_table(self, table: Callable[[], np.ndarray] | None) -> None:
        """Read the positions of the nodes added ``in_table`` from ``table()`` (row i: node i) in one call.

        ``table()[i]`` must equal node i's own position callable at any moment: it is a faster
        way to the same numbers (the world's body table), not another model."""
        self._position_table = table

    def _node_arrays(self) -> tuple[np.ndarray, np.ndarray, bool, bool]:
        """Node ids by row, whether each is in the position table, and whether any and every one is (kept
        until a node is added: the range query asks at every frame, and at 10,000 nodes the two scans cost
        most of its positions' 9 us)."""
        ids = self._arrays[0]
        if len(ids) != len(self._order):
            ids = np.array(self._order, np.int64)
            in_table = np.array([i in self._table_ids for i in self._order], bool)
            self._arrays = (ids, in_table, bool(in_table.any()), bool(in_table.all()))
            self._identity = bool(np.array_equal(ids, np.arange(len(ids))))
        return self._arrays

    def node_ids(self) -> np.ndarray:
        """Node ids by row (row k is the k-th node added)."""
        return self._node_arrays()[0]

    def rx_gains_db(self) -> tuple[np.ndarray, float, bool]:
        """Each node's receive gain by row, the largest, and whether any is not zero (kept until a node is
        added: a transmission reads them, and at 10,000 nodes a scan per frame is not free)."""
        if len(self._rx_gains[0]) != len(self._order):
            gains = np.array([self.nodes[i].rx_gain_db for i in self._order], float)
            self._rx_gains = (gains, float(gains.max()) if len(gains) else 0.0, bool(gains.any()))
        return self._rx_gains

    def cutoff_range_m(self, source: int) -> float:
        """Beyond this distance the median received power of ``source`` is under ``cutoff_dbm`` at the node
        with the highest receive gain."""
        kept = self._cutoff_ranges.get(source)
        if kept is not None and kept[0] == len(self._order):  # kept until a node is added
            return kept[1]
        c, src = self.config, self.nodes[source]
        _, best_rx, _ = self.rx_gains_db()
        excess_db = src.tx_power_dbm + src.tx_gain_db + best_rx - c.cutoff_dbm - c.reference_loss_db
        reach_m = c.reference_distance_m * 10 ** (excess_db / (10 * c.path_loss_exponent))
        self._cutoff_ranges[source] = (len(self._order), reach_m)
        return reach_m

    def positions(self) -> np.ndarray:
        """(nodes, 3) positions by row: from the position table for the nodes in it, else each node's own.

        When every node is in the table and the table hands back the very array of the last call (the
        world's changes only with a physics step), the last answer is still true and is returned again."""
        ids, in_table, some, all_in = self._node_arrays()
        table = self._position_table() if self._position_table is not None and some else None
        every = table is not None and all_in
        if every and self._positions[0] is table and len(self._positions[1]) == len(ids):
            return self._positions[1]
        if every and self._identity:  # row k is node k: the table's first rows are the positions
            where = table[:len(ids)]
        else:
            where = np.empty((len(ids), 3))
            if table is not None:
                where[in_table] = table[ids[in_table]]
            else:
                in_table = np.zeros(len(ids), bool)
            for k in np.flatnonzero(~in_table).tolist():
                where[k] = self.nodes[self._order[k]].position()
        if every:  # the table array is held, so no later array can take its identity
            last = self._positions[1]
            common = min(len(last), len(where))
            if common and not self.compiled:  # (only ``AirNear`` asks, and the compiled path keeps none)
                self._travel_m += float(np.sqrt(((where[:common] - last[:common]) ** 2).sum(axis=1)).max())
            self._positions = (table, where)
            self._grid = None
        else:
            self._tracked = False
        return where

    def _grid_for(self, where: np.ndarray) -> CellGrid:
        """The cell grid of ``where`` (built once per positions array), cells as wide as the largest cutoff
        range of any node plus ``LINK_MARGIN_M``."""
        if self._grid is None or self._grid[0] is not where:
            nodes, cell_m = self._max_range
            if nodes != len(self._order):
                cell_m = max(self.cutoff_range_m(i) for i in self._order) + LINK_MARGIN_M
                self._max_range = (len(self._order), cell_m)
            self._grid = (where, CellGrid(where[:, :2], cell_m))
        return self._grid[1]

    def in_range(self, source: int) -> tuple[list[int], np.ndarray]:
        """The other nodes within ``cutoff_range_m`` of ``source``, in the order they were added, and
        their distances (m)."""
        rows, d = self._rows_in_range(source)
        return [self._order[k] for k in rows.tolist()], d

    def _rows_in_range(self, source: int) -> tuple[np.ndarray, np.ndarray]:
        ids = self.node_ids()
        if len(ids) < 2:
            return np.zeros(0, np.int64), np.zeros(0)
        where = self.positions()
        sx, sy, sz = where[self.row_of[source]]
        if self.grid_min_nodes is None or len(ids) < self.grid_min_nodes or where is not self._positions[1]:
            d = distances_m(where, sx, sy, sz)
            keep = (d <= self.cutoff_range_m(source)) & (ids != source)
            return np.flatnonzero(keep), d[keep]
        grid = self._grid_for(where)
        if range_query_compiled.enabled:  # the same rows and distances in one compiled call
            return range_query_compiled.rows_in_range(grid, where, ids, source, (sx, sy, sz),
                                                      self.cutoff_range_m(source))
        rows = grid.candidates(sx, sy)  # a superset, in row order: the scan's test on it
        d = distances_m(where[rows], sx, sy, sz)
        keep = (d <= self.cutoff_range_m(source)) & (ids[rows] != source)
        return rows[keep], d[keep]

    def received_power_dbm(self, source: int, receivers: list[int] | np.ndarray, d_m: np.ndarray | None = None,
                           rows: np.ndarray | None = None) -> np.ndarray:
        """At each receiver (node ids); ``d_m`` and ``rows``: their distances and rows, if known already."""
        c, src = self.config, self.nodes[source]
        if d_m is None:
            where = self.positions()
            d_m = distances_m(where[[self.row_of[int(r)] for r in receivers]], *where[self.row_of[source]])
        power = (src.tx_power_dbm + src.tx_gain_db) - phy.path_loss_db(d_m, c.path_loss_exponent,
                                                                         c.reference_loss_db, c.reference_distance_m)
        links, board, boards, draws = self._received_terms(source, receivers, rows)
        power += links + board + (np.zeros(len(receivers)) if boards is None else boards)
        gains, _, any_gain = self.rx_gains_db()
        if any_gain:
            if rows is None:
                rows = np.array([self.row_of[int(r)] for r in receivers], np.int64)
            power += gains[rows]
        if draws is not None:
            power += c.fading_sigma_db * draws
        return power

    def _received_terms(self, source: int, receivers: list[int] | np.ndarray,
                        rows: np.ndarray | None) -> tuple[np.ndarray, float, np.ndarray | None, np.ndarray | None]:
        """What the received powers add to the path loss: the links' shadowing, the sender's board offset, the
        receivers' (None: no board offsets) and the fading's standard normal draws (None: no fading)."""
        boards = (np.array([self.shadowing.board_db(int(r)) for r in receivers]) if self.shadowing.board_sigma_db
                  else None)
        draws = self.fading.standard_normal(len(receivers)) if self.config.fading_sigma_db > 0 else None
        return self._links_db(source, receivers, rows), self.shadowing.board_db(source), boards, draws

    def _heard_compiled(self, source: int, receivers: np.ndarray, d_m: np.ndarray,
                        rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``received_power_dbm`` in milliwatts, then the rows and powers at least the cutoff, in one compiled
        loop (``air_compiled.heard``: the same floats)."""
        links, board, boards, draws = self._received_terms(source, receivers, rows)
        gains, _, any_gain = self.rx_gains_db()
        return air_compiled.heard(rows, d_m, self.nodes[source].tx_power_dbm + self.nodes[source].tx_gain_db,
                                  self.config, links, board, boards, (gains, any_gain), draws, self.cutoff_mw)

    def _links_db(self, source: int, receivers: list[int] | np.ndarray, rows: np.ndarray | None) -> np.ndarray:
        if not self.shadowing.sigma_db:
            return self.shadowing.links_db(source, receivers)
        if len(self._order) > LINK_ROWS_MAX:
            if rows is None or self._grid is None:
                return self.shadowing.links_db(source, receivers)
            return self._links_near_db(source, rows)
        kept = self._link_rows.get(source)
        if kept is None or len(kept) != len(self._order):
            kept = self._link_rows[source] = self.shadowing.links_db(source, self._order)
        if rows is None:
            rows = np.array([self.row_of[int(r)] for r in receivers], np.int64)
        return kept[rows]

    def _links_near_db(self, source: int, rows: np.ndarray) -> np.ndarray:
        """``_links_db`` on the grid: each sender keeps its links to every node within its cutoff range plus
        ``LINK_MARGIN_M`` of where it last drew them, and draws again only when asked for a node outside
        them (links are static: the same values, drawn less often)."""
        kept = self._near_links.get(source)
        if kept is not None and len(kept[0]):
            if self.compiled:
                values = air_compiled.kept_links(kept[0], kept[1], rows)
                if values is not None:
                    return values
            else:
                at = np.minimum(np.searchsorted(kept[0], rows), len(kept[0]) - 1)
                if np.array_equal(kept[0][at], rows):
                    return kept[1][at]
        where = self.positions()
        sx, sy, sz = where[self.row_of[source]]
        reach_m = self.cutoff_range_m(source) + LINK_MARGIN_M
        if range_query_compiled.enabled:  # the same rows, but for the sender's own (never a receiver)
            near, _ = range_query_compiled.rows_in_range(self._grid_for(where), where, self.node_ids(), source,
                                                         (sx, sy, sz), reach_m)
        else:
            near = self._grid_for(where).candidates(sx, sy)
            near = near[distances_m(where[near], sx, sy, sz) <= reach_m]
        values = self.shadowing.links_db(source, self.node_ids()[near])
        self._near_links[source] = (near, values)
        return values[np.searchsorted(near, rows)]

    # --- sensing -------------------------------------------------------------------
    def _on_air(self, near: tuple[np.ndarray, float, float] | None) -> list[Transmission]:
        """The transmissions on the air that may reach nodes ``near`` (see ``Transmission.near``), in start
        order: all of them, unless positions are tracked and enough are on the air to make the test pay."""
        if near is None or not self._tracked or len(self.active) < AIR_NEAR_MIN:
            return list(self.active.values())
        return self._air.near(*near)

    def _signal_mw(self, rows: np.ndarray, exclude_locked: bool = False,
                   near: tuple[np.ndarray, float, float] | None = None,
                   on_air: list[Transmission] | None = None) -> np.ndarray:
        """Sum of the signals each row hears, in the order the transmissions started (optionally not
        counting the one it is locked onto); ``near``: the rows lie within that reach (``_on_air``);
        ``on_air``: ``_on_air(near)`` already found at this instant."""
        total = np.zeros(len(rows))
        locked = self.rows["locked_tx"][rows] if exclude_locked else None
        for tx in self._on_air(near) if on_air is None else on_air:
            heard = tx.dense_mw[rows]
            total += np.where(locked == tx.tx_id, 0.0, heard) if exclude_locked else heard
        return total

    def energy_dbm(self, node_id: int) -> float:
        """Energy in the channel at a node: noise plus every signal it hears.

        Every transmission on the air is visited (``_on_air`` is not asked): for one node, reading a
        transmission's power there costs less than the test that would skip it (on the 10,000-robot
        field, 56 on the air: 20 us a call against 39 us, the same sums)."""
        row = self.row_of[node_id]
        if self.compiled:
            return float(phy.mw_to_db(self.noise_mw + air_compiled.energy_mw(row, self._heard)))
        signals = 0
        for tx in self.active.values():
            heard = tx.dense_mw[row]
            if heard:
                signals += float(heard)
        return float(phy.mw_to_db(self.noise_mw + signals))

    def channel_clear(self, node_id: int) -> bool:
        """Energy-detection CCA (mode 1)."""
        return self.energy_dbm(node_id) < self.config.cca_threshold_dbm

    # --- transmitting ----------------------------------------------------------------
    def transmit(self, frame: Frame) -> Iterator[simpy.Event]:
        """Put ``frame`` on the air for its duration (a SimPy sub-process of the sender's MAC)."""
        now = self.env.now
        tx = Transmission(self._next_tx, frame, now, now + phy.airtime_s(frame.psdu))
        self._next_tx += 1
        r = self.rows
        sender = self.row_of[frame.source]
        if r["locked_tx"][sender] >= 0:  # half duplex: transmitting ends the reception under way
            self._report_lost(np.array([sender]), "busy")
        r["transmitting"][sender] = True
        rows, d_m = self._rows_in_range(frame.source)
        self._take_slot(tx)
        if len(rows) and not (self.compiled and self._arrive(tx, rows, d_m)):
            others = self.node_ids()[rows]
            if self.compiled:
                tx.rows, tx.power_mw = self._heard_compiled(frame.source, others, d_m, rows)
            else:
                power = phy.db_to_mw(self.received_power_dbm(frame.source, others, d_m, rows))
                heard = power >= self.cutoff_mw
                tx.rows = rows[heard]
                tx.power_mw = power[heard]
            if len(tx.rows):
                if self._tracked and not self.compiled:
                    tx.near = (self.positions()[sender], self.cutoff_range_m(frame.source), self._travel_m)
                self._signals_start(tx)
                tx.dense_mw[tx.rows] = tx.power_mw
        self.active[tx.tx_id] = tx  # (after every one on the air already: ids ascend in start order)
        if tx.near is not None:
            self._air.add(tx.tx_id, tx, *tx.near)
        yield self.env.timeout(tx.end_s - now)
        self._end(tx)

    def _arrive(self, tx: Transmission, rows: np.ndarray, d_m: np.ndarray) -> bool:
        """``_heard_compiled``, ``_signals_start`` and the column on the air in one compiled call
        (``air_compiled.arrive``) where there are no board offsets, no fading and no ordered log (the field's
        and the table's case); False, with nothing done, elsewhere. The links are those kept (drawn first, as
        ``_links_db`` draws them, where they are not)."""
        source, c = tx.frame.source, self.config
        if (not air_compiled.one_call or self.ordered or self.shadowing.board_sigma_db or c.fading_sigma_db > 0
                or not self.shadowing.sigma_db):
            return False
        if len(self._order) > LINK_ROWS_MAX:  # as _links_near_db: the links kept near the sender
            kept = self._near_links.get(source) if self._grid is not None else None
            links = (kept[0], kept[1], False) if kept is not None and len(kept[0]) else None
        else:  # as _links_db: a row of links per sender
            kept = self._link_rows.get(source)
            links = (rows, kept, True) if kept is not None and len(kept) == len(self._order) else None
        gains, _, any_gain = self.rx_gains_db()
        src = self.nodes[source]

        def one_call(links: tuple[np.ndarray, np.ndarray, bool]) -> tuple | None:
            return air_compiled.arrive(rows, d_m, links, src.tx_power_dbm + src.tx_gain_db, c,
                                       self.shadowing.board_db(source), (gains, any_gain), self.cutoff_mw,
                                       self._heard, self.rows, tx.tx_id, self.env.now,
                                       tx.frame.psdu, self.noise_mw, INTERFERENCE_FLOOR_FACTOR * self.noise_mw)
        self._room_to_hear(rows)
        out = None if links is None else one_call(links)
        if out is None:  # a sender's first frame, or a receiver beyond its kept links: drawn as the steps draw them
            out = one_call((rows, self._links_db(source, self.node_ids()[rows], rows), False))
        tx.rows, tx.power_mw, take, taken, interference, lock, lost, bounds = out
        if len(tx.rows):
            self._started(tx, take, taken, interference, lock, lost, bounds)
            tx.dense_mw[tx.rows] = tx.power_mw
        return True

    def _started(self, tx: Transmission, take: np.ndarray, taken: bool, interference: np.ndarray, lock: np.ndarray,
                 lost: np.ndarray, bounds: np.ndarray) -> None:
        """After ``air_compiled.begin``: the receptions capture took reported lost and the rows locked, then
        the losses at the frame's start counted, by fate."""
        if taken:
            self._report_lost(tx.rows[take], "collision")
            air_compiled.lock(tx.rows, lock, tx.power_mw, interference, tx.tx_id, self.env.now, tx.frame.psdu,
                              INTERFERENCE_FLOOR_FACTOR * self.noise_mw, self.rows)
        start = 0
        for name, end in zip(LOSSES, bounds.tolist(), strict=True):
            if end > start:
                self.on_fates(tx.frame, lost[start:end], name)
            start = end

    def _signals_start(self, tx: Transmission) -> None:
        """``tx`` reaches its receivers: each one is busy, locks onto it, or loses it at once."""
        r, rows, p, c = self.rows, tx.rows, tx.power_mw, self.config
        floor = INTERFERENCE_FLOOR_FACTOR * self.noise_mw
        if self.compiled:  # the segments closed, the fates, and the locks, in one call
            self._room_to_hear(rows)
            codes, take, taken, sinr_db, interference, lock, lost, bounds = air_compiled.begin(
                rows, p, self._heard, r, tx.tx_id, self.env.now, tx.frame.psdu, self.noise_mw,
                floor, c.capture, c.capture_threshold_db, c.sync_threshold_db)
            if not self.ordered:
                self._started(tx, take, taken, interference, lock, lost, bounds)
                return
            busy, collided, lost = codes == air_compiled.BUSY, codes == air_compiled.COLLISION, codes != 0
            lost &= ~busy
            unlocked = taken
        else:
            on_air = self._on_air(tx.near)  # the same transmissions for both sums: nothing starts or ends between
            self._close_segments(rows, tx.near, on_air)
            interference = self._signal_mw(rows, on_air=on_air)
            sinr_db = 10 * np.log10(p / (self.noise_mw + interference))
            transmitting = r["transmitting"][rows]
            locked = (r["locked_tx"][rows] >= 0) & ~transmitting
            take = np.zeros(len(rows), bool)
            if c.capture:
                take = locked & (10 * np.log10(p / np.where(locked, r["power_mw"][rows], 1.0))
                                 >= c.capture_threshold_db)
            idle = ~transmitting & (~locked | take)
            lock = idle & (sinr_db >= c.sync_threshold_db)
            lost = idle & ~lock
            busy = transmitting | (locked & ~take)
            collided = lost & (interference > floor)
            unlocked = True
        if self.ordered:
            fate = np.full(len(rows), "", object)
            fate[busy] = "busy"
            fate[lost] = np.where(collided[lost], "collision", "noise")
            rssi = np.round(10 * np.log10(p)).astype(int).tolist()
            for k in np.flatnonzero((fate != "") | take).tolist():
                if take[k]:
                    self._report_lost(rows[k:k + 1], "collision")
                if fate[k]:
                    self.on_fate(tx.frame, self._order[rows[k]], fate[k], rssi[k], float(sinr_db[k]))
        else:
            if take.any():
                self._report_lost(rows[take], "collision")
            for name, which in (("busy", busy), ("collision", collided), ("noise", lost & ~collided)):
                if which.any():
                    self.on_fates(tx.frame, rows[which], name)
        if not unlocked:  # the compiled call locked them
            return
        if self.compiled:
            air_compiled.lock(rows, lock, p, interference, tx.tx_id, self.env.now, tx.frame.psdu, floor, r)
            return
        new = rows[lock]
        r["locked_tx"][new], r["power_mw"][new] = tx.tx_id, p[lock]
        r["last_s"][new] = r["start_s"][new] = self.env.now
        r["psdu"][new], r["log_success"][new] = tx.frame.psdu, 0.0
        r["interfered"][new], r["min_sinr"][new] = interference[lock] > floor, math.inf

    def _close_segments(self, rows: np.ndarray, near: tuple[np.ndarray, float, float] | None,
                        on_air: list[Transmission] | None = None) -> None:
        """Account for each locked row's bits since the last change of its interference (``near`` and
        ``on_air`` as for ``_signal_mw``)."""
        r, now = self.rows, self.env.now
        rows = rows[r["locked_tx"][rows] >= 0]
        if not len(rows):
            return
        start = np.maximum(r["last_s"][rows], r["start_s"][rows] + PREAMBLE_S)
        due = now > start
        if due.any():
            seg = rows[due]
            interference = self._signal_mw(seg, exclude_locked=True, near=near, on_air=on_air)
            r["interfered"][seg] |= interference > INTERFERENCE_FLOOR_FACTOR * self.noise_mw
            sinr = r["power_mw"][seg] / (self.noise_mw + interference)
            r["min_sinr"][seg] = np.minimum(r["min_sinr"][seg], sinr)
            bits = (now - start[due]) / BIT_S
            r["log_success"][seg] += self._log_success(sinr, bits, r["psdu"][seg])
        r["last_s"][rows] = np.maximum(r["last_s"][rows], now)

    def _log_success(self, sinr_linear: np.ndarray, bits: np.ndarray, psdu: np.ndarray) -> np.ndarray:
        if self.config.error_model == "cc2420":
            total_bits = (phy.SHR_PHR_BYTES - phy.PREAMBLE_BYTES + psdu) * 8
            prr = phy.cc2420_prr(10 * np.log10(sinr_linear))
            with np.errstate(divide="ignore"):
                return np.where(prr <= 0, -math.inf, (bits / total_bits) * np.log(prr))
        # (the reference medium skips SINRs above 18.7 dB, where the BER underflows to 0; over arrays
        # the mask cost more than the sums it saved: bench/scale.py measured 0.74x)
        ber = phy.oqpsk_ber(sinr_linear)
        with np.errstate(divide="ignore"):
            return np.where(ber >= 1, -math.inf, bits * np.log1p(-ber))

    def _end(self, tx: Transmission) -> None:
        r, rows = self.rows, tx.rows
        r["transmitting"][self.row_of[tx.frame.source]] = False
        if self.compiled:  # the segments closed with tx still among the signals, tx off the air, and its rows
            mine, success, rssi_array, sinr_array, interfered = air_compiled.end(
                rows, tx.tx_id, self._heard, self.env.now, r, self.noise_mw, INTERFERENCE_FLOOR_FACTOR * self.noise_mw)
            self._off_air(tx)
            if not len(mine):
                return
            ok = self.errors.random(len(mine)) < success
        else:
            self._close_segments(rows, tx.near)  # with tx still among the signals, as the reference closes them
            self._off_air(tx)
            self._air.remove(tx.tx_id)
            mine = rows[r["locked_tx"][rows] == tx.tx_id]
            if not len(mine):
                return
            ok = self.errors.random(len(mine)) < np.exp(r["log_success"][mine])
            power = r["power_mw"][mine]
            sinr = np.where(r["min_sinr"][mine] < math.inf, r["min_sinr"][mine], power / self.noise_mw)
            rssi_array = np.round(10 * np.log10(power)).astype(int)
            sinr_array = 10 * np.log10(sinr)
            interfered = r["interfered"][mine]
            r["locked_tx"][mine] = -1
        if self.ordered:
            rssi, sinr_db = rssi_array.tolist(), sinr_array.tolist()
            for k, row in enumerate(mine.tolist()):
                if ok[k]:
                    self.on_frame(self._order[row], tx.frame, rssi[k], sinr_db[k])
                else:
                    fate = "collision" if interfered[k] else "noise"
                    self.on_fate(tx.frame, self._order[row], fate, rssi[k], sinr_db[k])
            return
        if self.compiled and self.on_frames is not None:  # the copies sorted out in one call
            delivered, rssi_ok, sinr_ok, lost, bounds = air_compiled.sort_out(mine, ok, interfered, rssi_array,
                                                                              sinr_array)
            if len(delivered):
                self.on_frames(tx.frame, delivered, rssi_ok, sinr_ok)
            collided, noise = bounds.tolist()
            if collided:
                self.on_fates(tx.frame, lost[:collided], "collision")
            if noise > collided:
                self.on_fates(tx.frame, lost[collided:noise], "noise")
            return
        if self.on_frames is not None:
            if ok.all():  # every copy intact (most, on a field): no losses to count
                self.on_frames(tx.frame, mine, rssi_array, sinr_array)
                return
            if ok.any():
                self.on_frames(tx.frame, mine[ok], rssi_array[ok], sinr_array[ok])
        else:
            for k in np.flatnonzero(ok).tolist():
                self.on_frame(self._order[int(mine[k])], tx.frame, int(rssi_array[k]), float(sinr_array[k]))
        for name, which in (("collision", ~ok & interfered), ("noise", ~ok & ~interfered)):
            if which.any():
                self.on_fates(tx.frame, mine[which], name)

    def _report_lost(self, rows: np.ndarray, fate: str) -> None:
        """The receptions under way at ``rows`` end, lost (``fate``), each of its own frame."""
        r = self.rows
        for row in rows.tolist():
            tx = self.active[int(r["locked_tx"][row])]
            r["locked_tx"][row] = -1
            power = float(r["power_mw"][row])
            sinr = float(r["min_sinr"][row]) if r["min_sinr"][row] < math.inf else power / self.noise_mw
            self.on_fate(tx.frame, self._order[row], fate, round(10 * math.log10(power)), 10 * math.log10(sinr))
