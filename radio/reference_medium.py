"""The medium one receiver at a time: the readable specification of ``radio.medium.Medium``.

The model is the one described in ``radio.medium``; this class keeps every
node's signals in a dict and walks a transmission's receivers in a Python
loop, as the medium was first written. ``Medium`` does the same work on rows
of arrays; tests/test_radio_medium.py runs both on the same traffic and
compares every fate, and bench/scale.py times one against the other.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import simpy

from radio import phy
from radio.medium import BIT_S, INTERFERENCE_FLOOR_FACTOR, PREAMBLE_S, Frame, Medium

BER_UNDERFLOW_SINR = 75.0  # exp(-10 g), annex E's largest term, is 0.0 in float64 beyond g = 74.5 (18.7 dB)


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
    signals: dict[int, float] = field(default_factory=dict)  # tx_id -> received mW
    transmitting: bool = False
    locked: Reception | None = None


class ReferenceMedium(Medium):
    """Always calls ``on_fate`` for each loss, in order (``on_fates`` is not used)."""

    air_kernels = False

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.state: dict[int, NodeState] = {}

    def _add_row(self, node_id: int) -> None:
        self.state[node_id] = NodeState()

    # --- sensing -------------------------------------------------------------------
    def energy_dbm(self, node_id: int) -> float:
        """Energy in the channel at a node: noise plus every signal it hears."""
        return float(phy.mw_to_db(self.noise_mw + sum(self.state[node_id].signals.values())))

    # --- transmitting ----------------------------------------------------------------
    def transmit(self, frame: Frame) -> Iterator[simpy.Event]:
        """Put ``frame`` on the air for its duration (a SimPy sub-process of the sender's MAC)."""
        now = self.env.now
        tx = Transmission(self._next_tx, frame, now, now + phy.airtime_s(frame.psdu))
        self._next_tx += 1
        sender = self.state[frame.source]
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
        node = self.state[receiver]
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
        self.state[tx.frame.source].transmitting = False
        for receiver in tx.power_mw:
            node = self.state[receiver]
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
