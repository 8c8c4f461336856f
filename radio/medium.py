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

import numpy as np
import simpy

from radio import phy
from radio.config import RadioConfig
from radio.links import Shadowing

INTERFERENCE_FLOOR_FACTOR = 10 ** (1 / 10) - 1  # interference that lifts the floor by 1 dB
PREAMBLE_S = phy.PREAMBLE_BYTES * phy.BYTE_S
BIT_S = 1.0 / phy.BIT_RATE_BPS
BER_UNDERFLOW_SINR = 75.0  # exp(-10 g), annex E's largest term, is 0.0 in float64 beyond g = 74.5 (18.7 dB)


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
    power_mw: dict[int, float] = field(default_factory=dict)


@dataclass
class Reception:
    tx: Transmission
    power_mw: float
    last_s: float
    log_success: float = 0.0
    interfered: bool = False
    min_sinr: float = math.inf


@dataclass
class NodeState:
    position: Callable[[], tuple[float, float, float]]
    tx_power_dbm: float
    signals: dict[int, float] = field(default_factory=dict)  # tx_id -> received mW
    transmitting: bool = False
    locked: Reception | None = None


class Medium:
    def __init__(self, env: simpy.Environment, config: RadioConfig, shadowing: Shadowing,
                 errors: np.random.Generator, fading: np.random.Generator,
                 on_fate: Callable[[Frame, int, str, float, float], None],
                 on_frame: Callable[[int, Frame, float, float], None]) -> None:
        """``on_fate(frame, receiver, fate, rssi_dbm, sinr_db)`` records a frame lost on the air;
        ``on_frame(receiver, frame, rssi_dbm, sinr_db)`` hands over a frame that arrived intact."""
        self.env, self.config, self.shadowing = env, config, shadowing
        self.errors, self.fading = errors, fading
        self.on_fate, self.on_frame = on_fate, on_frame
        self.nodes: dict[int, NodeState] = {}
        self.noise_mw = float(phy.db_to_mw(phy.thermal_noise_dbm(config.noise_figure_db)))
        self.cutoff_mw = float(phy.db_to_mw(config.cutoff_dbm))
        self._next_tx = 0
        self.active: dict[int, Transmission] = {}
        self._order: list[int] = []  # node ids in the order they were added
        self._table_ids: set[int] = set()
        self._position_table: Callable[[], np.ndarray] | None = None
        self._arrays = (np.zeros(0, np.int64), np.zeros(0, bool))

    def add_node(self, node_id: int, position: Callable[[], tuple[float, float, float]], tx_power_dbm: float,
                 in_table: bool = False) -> None:
        """``in_table``: the node's position is also row ``node_id`` of the position table (see below)."""
        if node_id in self.nodes:
            raise ValueError(f"radio node {node_id} exists already")
        self.nodes[node_id] = NodeState(position, tx_power_dbm)
        self._order.append(node_id)
        if in_table:
            self._table_ids.add(node_id)

    def use_position_table(self, table: Callable[[], np.ndarray] | None) -> None:
        """Read the positions of the nodes added ``in_table`` from ``table()`` (row i: node i) in one call.

        ``table()[i]`` must equal node i's own position callable at any moment: it is a faster
        way to the same numbers (the world's body table), not another model."""
        self._position_table = table

    def _node_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """Node ids in the order added, and whether each is in the position table."""
        ids, _ = self._arrays
        if len(ids) != len(self._order):
            ids = np.array(self._order, np.int64)
            self._arrays = (ids, np.array([i in self._table_ids for i in self._order], bool))
        return self._arrays

    def cutoff_range_m(self, source: int) -> float:
        """Beyond this distance the median received power of ``source`` is under ``cutoff_dbm``."""
        c = self.config
        excess_db = self.nodes[source].tx_power_dbm - c.cutoff_dbm - c.reference_loss_db
        return c.reference_distance_m * 10 ** (excess_db / (10 * c.path_loss_exponent))

    def positions(self, ids: np.ndarray) -> np.ndarray:
        """(len(ids), 3) positions of the nodes ``ids``."""
        out = np.empty((len(ids), 3))
        if self._position_table is None or not self._table_ids:
            for k, node in enumerate(ids.tolist()):
                out[k] = self.nodes[node].position()
            return out
        in_table = np.array([i in self._table_ids for i in ids.tolist()], bool)
        out[in_table] = self._position_table()[ids[in_table]]
        for k in np.flatnonzero(~in_table).tolist():
            out[k] = self.nodes[int(ids[k])].position()
        return out

    def in_range(self, source: int) -> tuple[list[int], np.ndarray]:
        """The other nodes within ``cutoff_range_m`` of ``source``, in the order they were added, and
        their distances (m)."""
        ids, in_table = self._node_arrays()
        if len(ids) < 2:
            return [], np.zeros(0)
        if self._position_table is not None and in_table.all():  # the fast path: one table read
            where = self._position_table()[ids]
        else:
            where = self.positions(ids)
        sx, sy, sz = where[ids == source][0]
        d = distances_m(where, sx, sy, sz)
        keep = (d <= self.cutoff_range_m(source)) & (ids != source)
        return ids[keep].tolist(), d[keep]

    # --- sensing -------------------------------------------------------------------
    def energy_dbm(self, node_id: int) -> float:
        """Energy in the channel at a node: noise plus every signal it hears."""
        return float(phy.mw_to_db(self.noise_mw + sum(self.nodes[node_id].signals.values())))

    def channel_clear(self, node_id: int) -> bool:
        """Energy-detection CCA (mode 1)."""
        return self.energy_dbm(node_id) < self.config.cca_threshold_dbm

    def received_power_dbm(self, source: int, receivers: list[int], d_m: np.ndarray | None = None) -> np.ndarray:
        """At each receiver; ``d_m``: their distances, if known already."""
        c, src = self.config, self.nodes[source]
        if d_m is None:
            where = self.positions(np.array([*receivers, source], np.int64))
            d_m = distances_m(where[:-1], *where[-1])
        d = d_m
        power = src.tx_power_dbm - phy.path_loss_db(d, c.path_loss_exponent, c.reference_loss_db,
                                                     c.reference_distance_m)
        board = self.shadowing.board_db(source)
        boards = (np.array([self.shadowing.board_db(r) for r in receivers]) if self.shadowing.board_sigma_db
                  else np.zeros(len(receivers)))
        power += self.shadowing.links_db(source, receivers) + board + boards
        if c.fading_sigma_db > 0:
            power += c.fading_sigma_db * self.fading.standard_normal(len(receivers))
        return power

    # --- transmitting ----------------------------------------------------------------
    def transmit(self, frame: Frame) -> Iterator[simpy.Event]:
        """Put ``frame`` on the air for its duration (a SimPy sub-process of the sender's MAC)."""
        now = self.env.now
        tx = Transmission(self._next_tx, frame, now, now + phy.airtime_s(frame.psdu))
        self._next_tx += 1
        sender = self.nodes[frame.source]
        if sender.locked is not None:  # half duplex: transmitting ends the reception under way
            self._fate(sender.locked, frame.source, "busy")
            sender.locked = None
        sender.transmitting = True
        others, d_m = self.in_range(frame.source)
        if others:
            powers_mw = phy.db_to_mw(self.received_power_dbm(frame.source, others, d_m)).tolist()
            for receiver, p_mw in zip(others, powers_mw, strict=True):
                if p_mw >= self.cutoff_mw:
                    tx.power_mw[receiver] = p_mw
                    self._signal_starts(receiver, tx, p_mw)
        self.active[tx.tx_id] = tx
        yield self.env.timeout(tx.end_s - now)
        self._end(tx)

    def _signal_starts(self, receiver: int, tx: Transmission, p_mw: float) -> None:
        node = self.nodes[receiver]
        self._close_segment(node)
        interference = sum(node.signals.values())
        node.signals[tx.tx_id] = p_mw
        sinr_db = 10 * math.log10(p_mw / (self.noise_mw + interference))
        rssi = round(10 * math.log10(p_mw))
        if node.transmitting:
            self.on_fate(tx.frame, receiver, "busy", rssi, sinr_db)
            return
        if node.locked is not None:
            locked = node.locked
            take_over = self.config.capture and (
                10 * math.log10(p_mw / locked.power_mw) >= self.config.capture_threshold_db)
            if not take_over:
                self.on_fate(tx.frame, receiver, "busy", rssi, sinr_db)
                return
            self._fate(locked, receiver, "collision")
            node.locked = None
            interference = sum(v for k, v in node.signals.items() if k != tx.tx_id)
            sinr_db = 10 * math.log10(p_mw / (self.noise_mw + interference))
        if sinr_db >= self.config.sync_threshold_db:
            node.locked = Reception(tx, p_mw, self.env.now,
                                    interfered=interference > INTERFERENCE_FLOOR_FACTOR * self.noise_mw)
        else:
            fate = "collision" if interference > INTERFERENCE_FLOOR_FACTOR * self.noise_mw else "noise"
            self.on_fate(tx.frame, receiver, fate, rssi, sinr_db)

    def _close_segment(self, node: NodeState) -> None:
        """Account for the locked frame's bits since the last change of interference."""
        rec = node.locked
        if rec is None:
            return
        now = self.env.now
        start = max(rec.last_s, rec.tx.start_s + PREAMBLE_S)
        if now > start:
            interference = sum(v for k, v in node.signals.items() if k != rec.tx.tx_id)
            if interference > INTERFERENCE_FLOOR_FACTOR * self.noise_mw:
                rec.interfered = True
            sinr = rec.power_mw / (self.noise_mw + interference)
            rec.min_sinr = min(rec.min_sinr, sinr)
            bits = (now - start) / BIT_S
            rec.log_success += self._log_success(sinr, bits, rec.tx.frame.psdu)
        rec.last_s = max(rec.last_s, now)

    def _log_success(self, sinr_linear: float, bits: float, psdu: int) -> float:
        if self.config.error_model == "cc2420":
            total_bits = (phy.SHR_PHR_BYTES - phy.PREAMBLE_BYTES + psdu) * 8
            prr = float(phy.cc2420_prr(10 * math.log10(sinr_linear)))
            return -math.inf if prr <= 0 else (bits / total_bits) * math.log(prr)
        if sinr_linear > BER_UNDERFLOW_SINR:  # every term of annex E's sum underflows: BER is exactly 0
            return 0.0
        ber = phy.oqpsk_ber_scalar(sinr_linear)
        return -math.inf if ber >= 1 else bits * math.log1p(-ber)

    def _end(self, tx: Transmission) -> None:
        del self.active[tx.tx_id]
        self.nodes[tx.frame.source].transmitting = False
        for receiver in tx.power_mw:
            node = self.nodes[receiver]
            self._close_segment(node)
            del node.signals[tx.tx_id]
            if node.locked is not None and node.locked.tx is tx:
                rec, node.locked = node.locked, None
                success = math.exp(rec.log_success)
                if self.errors.random() < success:
                    sinr = rec.min_sinr if rec.min_sinr < math.inf else rec.power_mw / self.noise_mw
                    self.on_frame(receiver, tx.frame, round(10 * math.log10(rec.power_mw)), 10 * math.log10(sinr))
                else:
                    self._fate(rec, receiver, "collision" if rec.interfered else "noise")

    def _fate(self, rec: Reception, receiver: int, fate: str) -> None:
        rssi = round(10 * math.log10(rec.power_mw))
        sinr = rec.min_sinr if rec.min_sinr < math.inf else rec.power_mw / self.noise_mw
        self.on_fate(rec.tx.frame, receiver, fate, rssi, 10 * math.log10(sinr))
