"""Every node's MAC as one compiled event loop over the medium's arrays (``RadioNetwork(mac_loop="compiled")``).

On the 10,000-robot field a beacon is five SimPy events (the MAC's wake, its
backoff, the turnaround, the frame's end, and the Python of the medium and
the network around them): about 200 us of Python a frame, two thirds of the
field's wall time, where the medium's compiled kernels take a third. This
loop runs the same MAC (``radio.mac``'s unslotted CSMA-CA or the TinyOS-2
backoff, broadcasts only) and the same medium (``radio.medium``'s compiled
kernels: range query, links, received powers, SINR segments, fates) for
every node, event after event, without Python between them:

- each node has at most one event pending, as its MAC process waits on one
  thing at a time; the events are a binary heap of nodes keyed by (time,
  SimPy event id, sequence), and SimPy's own order of equal times is its
  event ids (the order events were scheduled), so the loop takes one id from
  SimPy's counter when a run begins and gives every event it schedules in
  that run that id, in sequence: the order of the processes, to the tie;
- a run processes the events due before the next SimPy event (compared as
  SimPy compares them: time, priority, id) and no further, so nothing the
  physics or the agents do can fall in between: positions and receivers are
  those the processes would see;
- the draws are the processes': each node's backoff stream and the medium's
  error stream are numpy's own generators, drawn through their C functions
  (``next_uint32``, ``next_double`` of numpy's ``bitgen`` interface) on their
  own state, so numpy's ``integers(0, 65536)`` (``next_uint32 >> 16``, as
  Lemire's method reduces a power of two), ``integers(0, 2 ** be)`` and
  ``random(n)`` and these are one stream (tested);
- times are the processes' sums: ``now + delay`` for every timeout, the end
  of a frame ``now + ((now + airtime) - now)`` as SimPy adds the delay.

What the loop leaves to Python, outside a run: the network's ``send``
(host drops, sequence numbers; ``send_many`` queues a population's tick in
one call, ``_enqueue_many``, each wake taking the next SimPy id as ``send``
by ``send`` would) and the frames' hand-over to hosts, in order, each with
its own time, at the end of each run (before any SimPy event; to a
``frames_receiver``, the world's populations, a run's copies in one call);
a sender's links where they are not kept yet; more slots, or wider lists of
what each node hears.

Scope: broadcast frames (a unicast ``send`` raises: ACKs and retries stay
the processes'), the annex-E error model, no board offsets, no fading, no
message log (the network picks the processes otherwise). A receive callback
sees each frame with its own time, but runs when the loop's run ends: it must
only store what it is given (the world's inboxes and populations do), not
schedule SimPy events.

Tested against the processes, every fate, delivery, RSSI, time and counter
and the streams' final states the same (``tests/test_radio_mac_compiled.py``:
crowds, CSMA-CA and TinyOS-2 with access failures, capture, full queues,
host drops, a node switched off and one added with frames on the air, the
cell grid on a walking field, links drawn again as senders move, backoffs
that tie to the bit, and a SimPy event at the very time of a frame's start).

Measured (``bench/scale.py``, one core, the processes in the same
invocation): the 10,000-robot field 0.36 -> 1.14 rtf from the start and
0.45 -> 1.29 in the steady state, the saturated 1,000-robot table 2.15 ->
3.24.
"""

from __future__ import annotations

import ctypes
import heapq
import itertools
import math
from collections import namedtuple
from typing import TYPE_CHECKING, Any

import numpy as np
import simpy

from radio import air_compiled, phy, range_query_compiled
from radio.config import RadioConfig
from radio.mac import BROADCAST, JIFFY_S
from radio.medium import INTERFERENCE_FLOOR_FACTOR, LINK_MARGIN_M, LINK_ROWS_MAX, Frame

if TYPE_CHECKING:
    from radio.network import RadioNetwork

IDLE, WOKEN, BACKOFF, TURNAROUND, ON_AIR = 0, 1, 2, 3, 4
"""A node's MAC: waiting for a frame, woken by one, in backoff (its event is a CCA), in the turnaround (its
event starts the frame) or on the air (its event ends it)."""

TINYOS2, CSMA = 0, 1

DONE, NEED_LINKS, NEED_ROOM, OUT_FULL = 0, 1, 2, 3
"""How a run ends: every event due is done; a sender's links are not kept; every slot is taken, or a list of
what a node hears is full; the hand-over buffers are full. All but the first are left with nothing changed,
to be done again."""

ENDED, ACCESS_FAILED = 0, 1
"""A record's kind: a frame's end (with its intact copies) or its ``channel_access_failure``."""

LOST_BUSY, LOST_COLLISION, LOST_NOISE = 0, 1, 2
"""Columns of the run's loss totals (``LOSSES`` of ``radio.medium``)."""

RECORDS_MAX = 4096
COPIES_MAX = 1 << 17
"""The hand-over buffers: a run that fills them stops, hands over, and goes on."""

LINK_BATCH_PAIRS = 2_000_000
"""Links are drawn for more senders than the one that asks until this many are drawn, in batches of an eighth
of it (``CompiledMacs._keep_links``; larger batches' temporaries, tens of MB, stayed in the allocator)."""

queue_in_one_call = True
"""Whether ``RadioNetwork.send_many`` queues its frames in one call (``enqueue_many``) rather than ``send`` by
``send``; benchmarks turn it off (the same frames, ids and draws)."""
hand_over_in_one_call = True
"""Whether a run's copies go to a ``frames_receiver`` in one call rather than to ``receive_many`` frame by
frame; benchmarks turn it off (the same copies)."""

_compiled = False
_call_u32: Any = None
_call_f64: Any = None


def _intrinsics() -> tuple[Any, Any]:
    """``_call_u32(function, state)`` and ``_call_f64(function, state)``: call numpy's ``uint32_t
    next_uint32(void *)`` or ``double next_double(void *)`` at address ``function`` on a generator's state."""
    from llvmlite import ir
    from numba import types
    from numba.extending import intrinsic

    def calling(result: Any) -> Any:
        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            kind = ir.FunctionType(context.get_value_type(result), [context.get_value_type(types.uintp)])
            return builder.call(builder.inttoptr(args[0], kind.as_pointer()), [args[1]])
        return codegen

    @intrinsic
    def call_u32(typingctx: Any, function: Any, state: Any) -> tuple[Any, Any]:
        return types.uint32(types.uintp, types.uintp), calling(types.uint32)

    @intrinsic
    def call_f64(typingctx: Any, function: Any, state: Any) -> tuple[Any, Any]:
        return types.float64(types.uintp, types.uintp), calling(types.float64)

    return call_u32, call_f64


Events = namedtuple("Events", "heap counts t e s")
"""The pending events: a binary heap of nodes (``heap``; ``counts``: its size, then the next sequence number)
keyed by each node's event time ``t``, SimPy id ``e`` and sequence ``s``."""
MacArrays = namedtuple("MacArrays", "phase queue q_head q_len limit current kind nb be tries min_be max_be "
                                    "max_csma max_congestion states next_u32 transmitted deferrals cca_dbm")
"""Each node's MAC by medium row: its phase, its queue (a ring of (frame id, PSDU, airtime) rows), the frame
it is sending, its backoff state and settings, its backoff stream's state address (and numpy's
``next_uint32``), its counters; and the CCA threshold."""
AirArrays = namedtuple("AirArrays", "heard_n heard_tx heard_mw on_air free_slots slot_of slot_tx tx_rows tx_n "
                                    "transmitting locked_tx power_mw last_s start_s psdu log_success interfered "
                                    "min_sinr noise_mw floor_mw capture capture_db sync_db errors_state next_double "
                                    "lost totals")
"""The medium: each row's list of what it hears on the air and its reception state (``Medium._heard``,
``Medium.rows``); the transmissions on the air (``on_air``: how many, the free slots, the next id), each
slot's id and receivers, each sender's slot; the error stream; and the losses counted (by fate and row, and
in total). (The medium's on-air matrix is the numpy path's: the loop neither reads nor writes it.)"""
Reach = namedtuple("Reach", "where ids use_grid order sorted_keys origin_x origin_y per cell_m cutoff_m tx_dbm "
                            "gains any_gain loss_per_decade_db reference_loss_db reference_distance_m cutoff_mw "
                            "link_rows link_db link_at link_n zero_links zeros_db")
"""Who hears a sender and at what power: positions, the cell grid, cutoff ranges, powers and gains, the path
loss, and each sender's kept links: ``link_n[row]`` rows and values from ``link_at[row]`` on in the pools
``link_rows`` and ``link_db`` (``link_n`` -1: none kept)."""
HandOver = namedtuple("HandOver", "records record_t copies rssi sinr counts")
"""What a run hands to the network: records (kind, frame id, first copy, copies) with their times, the intact
copies' rows, RSSI and SINR, and how many records and copies there are."""

NORMAL = 1
"""SimPy's priority of a timeout and of ``succeed``: every event of the loop's."""
UNIT_BACKOFF_S, CCA_S, TURNAROUND_S = phy.UNIT_BACKOFF_S, phy.CCA_S, phy.TURNAROUND_S
PREAMBLE_S, BIT_S = phy.PREAMBLE_BYTES * phy.BYTE_S, 1.0 / phy.BIT_RATE_BPS
COEFFICIENTS, RATES, BER_ZERO_SINR = air_compiled.COEFFICIENTS, air_compiled.RATES, phy.BER_ZERO_SINR


# --- the event heap --------------------------------------------------------------------------------
def _before(a: int, b: int, ev: Events) -> bool:
    if ev.t[a] != ev.t[b]:
        return ev.t[a] < ev.t[b]
    if ev.e[a] != ev.e[b]:
        return ev.e[a] < ev.e[b]
    return ev.s[a] < ev.s[b]


def _push(ev: Events, row: int, t: float, e: int) -> None:
    """Schedule ``row``'s event at ``t`` with SimPy id ``e``."""
    heap, counts = ev.heap, ev.counts
    ev.t[row], ev.e[row], ev.s[row] = t, e, counts[1]
    counts[1] += 1
    k = counts[0]
    counts[0] += 1
    heap[k] = row
    while k > 0:
        parent = (k - 1) // 2
        if not _before(heap[k], heap[parent], ev):
            break
        heap[k], heap[parent] = heap[parent], heap[k]
        k = parent


def _pop(ev: Events) -> None:
    heap, counts = ev.heap, ev.counts
    n = counts[0] - 1
    counts[0] = n
    heap[0] = heap[n]
    k = 0
    while True:
        low, left, right = k, 2 * k + 1, 2 * k + 2
        if left < n and _before(heap[left], heap[low], ev):
            low = left
        if right < n and _before(heap[right], heap[low], ev):
            low = right
        if low == k:
            return
        heap[k], heap[low] = heap[low], heap[k]
        k = low


def _before_limit(t: float, e: int, limit_t: float, limit_priority: int, limit_e: int) -> bool:
    """Whether an event of the loop's at ``t`` with id ``e`` comes before SimPy's event (``limit_*``), as
    SimPy orders its queue: by time, priority, id."""
    if t != limit_t:
        return t < limit_t
    if limit_priority != NORMAL:
        return limit_priority > NORMAL
    return e < limit_e


# --- the MAC -----------------------------------------------------------------------------------------
def _enqueue(row: int, t: float, e: int, wake: bool, frame_id: float, psdu: float, airtime_s: float,
             heap: np.ndarray, counts: np.ndarray, ev_t: np.ndarray, ev_e: np.ndarray, ev_s: np.ndarray,
             phase: np.ndarray, queue: np.ndarray, q_head: np.ndarray, q_len: np.ndarray, limit: np.ndarray) -> bool:
    """``Mac.enqueue`` of a frame at ``t``; a node waiting for a frame wakes (``wake``; only then is ``e``, a
    SimPy id, used). False: the queue is full. (Plain arrays, not ``Events`` and ``MacArrays``: a call per
    frame, and numba unboxes every array of a tuple.)"""
    if q_len[row] >= limit[row]:
        return False
    at = (q_head[row] + q_len[row]) % queue.shape[1]
    queue[row, at, 0], queue[row, at, 1], queue[row, at, 2] = frame_id, psdu, airtime_s
    q_len[row] += 1
    if wake and phase[row] == IDLE:
        phase[row] = WOKEN
        _push(Events(heap, counts, ev_t, ev_e, ev_s), row, t, e)
    return True


def _enqueue_many(rows: np.ndarray, t: float, first_e: int, frames: np.ndarray, heap: np.ndarray,
                  counts: np.ndarray, ev_t: np.ndarray, ev_e: np.ndarray, ev_s: np.ndarray, phase: np.ndarray,
                  queue: np.ndarray, q_head: np.ndarray, q_len: np.ndarray, limit: np.ndarray,
                  queued: np.ndarray) -> int:
    """``_enqueue`` of each frame in turn (``frames``: rows of frame id, PSDU, airtime), a waiting node's wake
    taking the next SimPy id from ``first_e`` on, as one ``_enqueue`` call after another would; returns how many
    ids were taken."""
    e = first_e
    for k in range(len(rows)):
        wake = phase[rows[k]] == IDLE
        queued[k] = _enqueue(rows[k], t, e, wake, frames[k, 0], frames[k, 1], frames[k, 2], heap, counts, ev_t,
                             ev_e, ev_s, phase, queue, q_head, q_len, limit)
        e += wake
    return e - first_e


def _backoff_s(row: int, congestion: bool, m: MacArrays) -> float:
    """The delay to a CCA: TinyOS-2's initial or congestion backoff (``rand16 % 310 + 10`` or ``% 70 + 10``
    jiffies), or CSMA-CA's U{0 .. 2^BE - 1} unit backoffs; then the CCA itself."""
    if m.kind[row] == TINYOS2:
        rand16 = np.int64(_call_u32(m.next_u32, m.states[row]) >> np.uint32(16))
        return float(rand16 % (70 if congestion else 310) + 10) * JIFFY_S + CCA_S
    units = 0
    if m.be[row] > 0:  # integers(0, 1) draws nothing
        units = np.int64(_call_u32(m.next_u32, m.states[row]) >> np.uint32(32 - m.be[row]))
    return float(units) * UNIT_BACKOFF_S + CCA_S


def _next_frame(row: int, now: float, e: int, ev: Events, m: MacArrays) -> None:
    """The MAC's loop between frames: the next queued frame's channel access begins, or the node waits."""
    if m.q_len[row] == 0:
        m.phase[row] = IDLE
        return
    h = m.q_head[row]
    m.current[row, :] = m.queue[row, h, :]
    m.q_head[row] = (h + 1) % m.queue.shape[1]
    m.q_len[row] -= 1
    m.nb[row], m.be[row], m.tries[row] = 0, m.min_be[row], 0
    m.phase[row] = BACKOFF
    _push(ev, row, now + _backoff_s(row, False, m), e)


def _record(kind: int, frame_id: float, t: float, out: HandOver) -> int:
    """A new hand-over record (its copies follow); its index."""
    k = out.counts[0]
    out.records[k, 0], out.records[k, 1], out.records[k, 2], out.records[k, 3] = kind, frame_id, out.counts[1], 0
    out.record_t[k] = t
    out.counts[0] += 1
    return k


def _cca(row: int, t: float, e: int, ev: Events, m: MacArrays, a: AirArrays, out: HandOver) -> None:
    """A backoff ends: TinyOS-2's loop ran out (no CCA), or the channel is assessed; clear, the turnaround;
    busy, another backoff or a ``channel_access_failure``."""
    failed = m.kind[row] == TINYOS2 and m.tries[row] >= m.max_congestion[row]
    if not failed:
        signals = air_compiled._signals_mw(row, a.heard_n, a.heard_tx, a.heard_mw, -1)
        if 10 * math.log10(a.noise_mw + signals) < m.cca_dbm:
            m.phase[row] = TURNAROUND
            _push(ev, row, t + TURNAROUND_S, e)
            return
        m.deferrals[row] += 1
        if m.kind[row] == TINYOS2:
            m.tries[row] += 1
        else:
            m.nb[row] += 1
            m.be[row] = min(m.be[row] + 1, m.max_be[row])
            failed = m.nb[row] > m.max_csma[row]
    if failed:
        _record(ACCESS_FAILED, m.current[row, 0], t, out)
        _next_frame(row, t, e, ev, m)
    else:
        _push(ev, row, t + _backoff_s(row, True, m), e)


# --- the medium --------------------------------------------------------------------------------------
def _scan(where: np.ndarray, ids: np.ndarray, source: int, sx: float, sy: float, sz: float,
          cutoff_m: float) -> tuple:
    """``Medium._rows_in_range`` without the grid: every row, ``distances_m``'s operations in its order."""
    n = where.shape[0]
    kept, distances = np.empty(n, np.int64), np.empty(n)
    m = 0
    for row in range(n):
        dx, dy, dz = where[row, 0] - sx, where[row, 1] - sy, where[row, 2] - sz
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d <= cutoff_m and ids[row] != source:
            kept[m], distances[m] = row, d
            m += 1
    return kept[:m], distances[:m]


def _within(row: int, reach_m: float, r: Reach) -> tuple:
    """The rows but ``row`` within ``reach_m`` of it (at most the grid's cell), and their distances."""
    x, y, z = r.where[row, 0], r.where[row, 1], r.where[row, 2]
    if r.use_grid:
        return range_query_compiled._in_range(r.order, r.sorted_keys, r.origin_x, r.origin_y, r.per, r.cell_m,
                                              r.where, r.ids, r.ids[row], x, y, z, reach_m)
    return _scan(r.where, r.ids, r.ids[row], x, y, z, reach_m)


def _in_range(row: int, r: Reach) -> tuple:
    """The rows within ``row``'s cutoff range, and their distances (``Medium._rows_in_range``)."""
    return _within(row, r.cutoff_m[row], r)


def _near(senders: np.ndarray, margin_m: float, r: Reach) -> tuple:
    """For each of ``senders``, the rows within its cutoff range plus ``margin_m``: all of them in one array,
    and how many each has."""
    counts = np.zeros(len(senders), np.int64)
    found = []
    for k in range(len(senders)):
        rows, _ = _within(senders[k], r.cutoff_m[senders[k]] + margin_m, r)
        found.append(rows)
        counts[k] = len(rows)
    out = np.empty(counts.sum(), np.int64)
    at = 0
    for k in range(len(senders)):
        out[at:at + counts[k]] = found[k]
        at += counts[k]
    return out, counts


def _links_kept(row: int, rows: np.ndarray, r: Reach) -> bool:
    if r.zero_links or not len(rows):
        return True
    n, at = r.link_n[row], r.link_at[row]
    return n >= 0 and air_compiled._kept_links(r.link_rows[at:at + n], r.link_db[at:at + n], rows)[1]


def _transmit(row: int, t: float, rows: np.ndarray, d_m: np.ndarray, m: MacArrays, a: AirArrays,
              r: Reach) -> None:
    """``Medium.transmit``'s start at ``t``: half duplex, then ``Medium._arrive`` on ``rows`` (the links, the
    received powers, each receiver's segment closed and its fate or lock) and the frame on the air."""
    if a.locked_tx[row] >= 0:  # transmitting ends the reception under way
        a.locked_tx[row] = -1
        a.lost[LOST_BUSY, row] += 1
        a.totals[LOST_BUSY] += 1
    a.transmitting[row] = True
    a.on_air[1] -= 1
    slot = a.free_slots[a.on_air[1]]
    tx_id = a.on_air[2]
    a.on_air[2] += 1
    a.slot_of[row], a.slot_tx[slot], a.tx_n[slot] = slot, tx_id, 0
    psdu = np.int64(m.current[row, 1])
    if len(rows):
        if r.zero_links:  # no shadowing: every link 0 dB
            kept_rows, kept_db, by_row = rows, r.zeros_db, True
        else:
            n, at = r.link_n[row], r.link_at[row]
            kept_rows, kept_db, by_row = r.link_rows[at:at + n], r.link_db[at:at + n], False
        _, heard, p_mw, take, taken, interference, lock, lost, bounds = air_compiled._arrive(
            rows, d_m, kept_rows, kept_db, by_row, r.tx_dbm[row], r.loss_per_decade_db, r.reference_loss_db,
            r.reference_distance_m, 0.0, r.gains, r.any_gain, r.cutoff_mw, a.heard_n, a.heard_tx, a.heard_mw,
            a.transmitting, a.locked_tx, a.power_mw, a.last_s, a.start_s, a.psdu, a.log_success,
            a.interfered, a.min_sinr, tx_id, t, psdu, a.noise_mw, a.floor_mw, a.capture, a.capture_db, a.sync_db,
            PREAMBLE_S, BIT_S, COEFFICIENTS, RATES, BER_ZERO_SINR)
        if taken:  # the receptions capture took are lost (``Medium._started``), then the rows lock
            for k in range(len(heard)):
                if take[k]:
                    a.locked_tx[heard[k]] = -1
                    a.lost[LOST_COLLISION, heard[k]] += 1
                    a.totals[LOST_COLLISION] += 1
            air_compiled._lock(heard, lock, p_mw, interference, tx_id, t, psdu, a.floor_mw, a.locked_tx, a.power_mw,
                               a.last_s, a.start_s, a.psdu, a.log_success, a.interfered, a.min_sinr)
        _count(lost, bounds, 0, a)
        a.tx_rows[slot, :len(heard)] = heard
        a.tx_n[slot] = len(heard)
    a.on_air[0] += 1


def _count(lost: np.ndarray, bounds: np.ndarray, first: int, a: AirArrays) -> None:
    """The losses of ``lost``, grouped by fate (group g ends at ``bounds[g]``; fates from ``first`` on)."""
    start = 0
    for g in range(len(bounds)):
        for k in range(start, bounds[g]):
            a.lost[first + g, lost[k]] += 1
        a.totals[first + g] += bounds[g] - start
        start = bounds[g]


def _end(row: int, t: float, m: MacArrays, a: AirArrays, out: HandOver) -> None:
    """``Medium._end`` at ``t``: the receivers' segments closed, the frame off the air, one error draw per
    receiver locked onto it, and its intact copies recorded for the network."""
    a.transmitting[row] = False
    slot = a.slot_of[row]
    mine, success, rssi, sinr, hit = air_compiled._end(
        a.tx_rows[slot, :a.tx_n[slot]], a.slot_tx[slot], a.heard_n, a.heard_tx, a.heard_mw, t, a.locked_tx,
        a.last_s, a.start_s, a.power_mw, a.interfered, a.min_sinr, a.log_success, a.noise_mw, a.floor_mw,
        PREAMBLE_S, BIT_S, COEFFICIENTS, RATES, BER_ZERO_SINR)
    a.on_air[0] -= 1
    a.free_slots[a.on_air[1]] = slot
    a.on_air[1] += 1
    record = _record(ENDED, m.current[row, 0], t, out)
    if not len(mine):
        return
    ok = np.empty(len(mine), np.bool_)
    for k in range(len(mine)):  # ``errors.random(len(mine))``
        ok[k] = _call_f64(a.next_double, a.errors_state) < success[k]
    delivered, rssi_ok, sinr_ok, lost, bounds = air_compiled._sort_out(mine, ok, hit, rssi, sinr)
    at = out.counts[1]
    for k in range(len(delivered)):
        out.copies[at + k], out.rssi[at + k], out.sinr[at + k] = delivered[k], rssi_ok[k], sinr_ok[k]
    out.counts[1] += len(delivered)
    out.records[record, 3] = len(delivered)
    _count(lost, bounds, LOST_COLLISION, a)


def _run(limit_t: float, limit_priority: int, limit_e: int, run_e: int, ev: Events, m: MacArrays, a: AirArrays,
         r: Reach, out: HandOver) -> tuple:
    """Process the events due before SimPy's next (``limit_t``, ``limit_priority``, ``limit_e``); the events
    scheduled get SimPy id ``run_e``. Returns ``DONE``, or why it stopped before an event (with nothing of
    that event done) and the node's row."""
    while ev.counts[0] > 0:
        row = ev.heap[0]
        t = ev.t[row]
        if not _before_limit(t, ev.e[row], limit_t, limit_priority, limit_e):
            return DONE, -1
        phase = m.phase[row]
        if phase == TURNAROUND:  # what the start needs first, so that stopping changes nothing
            if a.on_air[1] == 0:
                return NEED_ROOM, row
            rows, d_m = _in_range(row, r)
            for k in range(len(rows)):  # (a superset of the rows that will hear it)
                if a.heard_n[rows[k]] == a.heard_tx.shape[1]:
                    return NEED_ROOM, row
            if not _links_kept(row, rows, r):
                return NEED_LINKS, row
            _pop(ev)
            m.transmitted[row] += 1
            _transmit(row, t, rows, d_m, m, a, r)
            m.phase[row] = ON_AIR
            _push(ev, row, t + ((t + m.current[row, 2]) - t), run_e)  # SimPy's ``now + (end - now)``
            continue
        if out.counts[0] == out.records.shape[0] or (
                phase == ON_AIR and out.counts[1] + a.tx_n[a.slot_of[row]] > out.copies.shape[0]):
            return OUT_FULL, row
        _pop(ev)
        if phase == WOKEN:
            _next_frame(row, t, run_e, ev, m)
        elif phase == BACKOFF:
            _cca(row, t, run_e, ev, m, a, out)
        else:
            _end(row, t, m, a, out)
            _next_frame(row, t, run_e, ev, m)
    return DONE, -1


KERNELS = ("_before", "_push", "_pop", "_before_limit", "_enqueue", "_enqueue_many", "_backoff_s", "_next_frame",
           "_record", "_cca", "_scan", "_within", "_in_range", "_near", "_links_kept", "_transmit", "_count", "_end",
           "_run")


def _compile() -> None:
    global _call_u32, _call_f64, _compiled
    from numba import njit

    if not range_query_compiled._compiled:  # (the loop calls their kernels)
        range_query_compiled._compile()
    if not air_compiled._compiled:
        air_compiled._compile()
    _call_u32, _call_f64 = _intrinsics()
    for name in KERNELS:  # each calls the others by their global names, compiled at its first call
        globals()[name] = njit(cache=True)(globals()[name])
    _compiled = True


def _generator_functions(rng: np.random.Generator) -> tuple[int, int, int]:
    """The address of ``rng``'s state and of its ``next_uint32`` and ``next_double`` (numpy's bitgen)."""
    interface = rng.bit_generator.ctypes
    address = ctypes.cast(interface.next_uint32, ctypes.c_void_p).value
    double = ctypes.cast(interface.next_double, ctypes.c_void_p).value
    return int(interface.state_address), int(address or 0), int(double or 0)


def applies(network: RadioNetwork) -> bool:
    """Whether the loop can run ``network``'s MACs: the medium's compiled kernels in use (``air_compiled``,
    ``range_query_compiled``), no message log, no board offsets, no fading, and SimPy's queue as this module
    reads it (``Environment._queue`` and ``_eid``, SimPy 4)."""
    medium, c = network.medium, network.config
    return bool(medium.compiled and air_compiled.one_call and range_query_compiled.enabled and not network.record
                and not c.board_sigma_db and c.fading_sigma_db == 0 and hasattr(network.env, "_queue")
                and hasattr(network.env, "_eid"))


class CompiledMacs:
    """A network's MACs as the loop above: its arrays, the SimPy event that runs it when its next event is
    due, and the hand-over of what a run produced to the network."""

    def __init__(self, network: RadioNetwork) -> None:
        if not _compiled:
            _compile()
        self.network, self.env, self.medium = network, network.env, network.medium
        self.frames: dict[int, Frame] = {}
        """The frames queued or on the air, by frame id (the loop holds ids)."""
        self._streams: list[tuple[int, np.random.Generator]] = []
        self._armed: list[tuple[float, int]] = []
        self._nodes = 0
        self.states = np.zeros(0, np.uint64)
        self._next_u32 = 0
        self.errors_state, _, self._next_double = _generator_functions(self.medium.errors)
        zeros_i = np.zeros(0, np.int64)
        self.heap, self.counts = zeros_i, np.zeros(2, np.int64)
        self.ev_t, self.ev_e, self.ev_s = np.zeros(0), zeros_i, zeros_i
        self.phase, self.q_head, self.q_len, self.limit = zeros_i, zeros_i, zeros_i, zeros_i
        self.queue, self.current = np.zeros((0, 1, 3)), np.zeros((0, 3))
        self.kind, self.nb, self.be, self.tries = zeros_i, zeros_i, zeros_i, zeros_i
        self.min_be, self.max_be, self.max_csma, self.max_congestion = zeros_i, zeros_i, zeros_i, zeros_i
        self.transmitted, self.deferrals = zeros_i, zeros_i
        """Frames each node put on the air, and its busy channel assessments (``Mac.transmitted``,
        ``Mac.deferrals``), by medium row."""
        self.slot_of, self.cutoff_m, self.tx_dbm = zeros_i, np.zeros(0), np.zeros(0)
        self.link_rows, self.link_db, self.link_at, self.link_n = zeros_i, np.zeros(0), zeros_i, zeros_i
        """Each sender's kept links, ``link_n[row]`` of them from ``link_at[row]`` on in the two pools (a
        sender's links drawn again are appended; the pools are compacted when they fill). A table of a row per
        sender, as wide as the most links any kept, was written row by row in scattered rows, and the
        kernel's transparent huge pages made each such row cost 2 MB of memory."""
        self._pool_used = 0
        self.on_air = np.array([0, 0, 0], np.int64)  # on the air, free slots, the next transmission id
        self.free_slots = zeros_i
        self.slot_tx, self.tx_n, self.tx_rows = zeros_i, zeros_i, np.zeros((0, 0), np.int64)
        self.records, self.record_t = np.zeros((RECORDS_MAX, 4), np.int64), np.zeros(RECORDS_MAX)
        self.copies, self.copy_rssi = np.zeros(COPIES_MAX, np.int64), np.zeros(COPIES_MAX, np.int64)
        self.copy_sinr, self.out_counts = np.zeros(COPIES_MAX), np.zeros(2, np.int64)
        self.totals = np.zeros(3, np.int64)
        self._zeros_db = np.zeros(0)
        self._arrays: tuple[Events, MacArrays, AirArrays] | None = None
        self.on_air[2] = self.medium._next_tx

    # --- nodes -------------------------------------------------------------------------------------
    def add_node(self, backoff: np.random.Generator) -> None:
        """The next node's backoff stream (its rows are made at the next run or ``enqueue``)."""
        state, next_u32, _ = _generator_functions(backoff)
        if self._next_u32 and next_u32 != self._next_u32:
            raise RuntimeError("mac_loop 'compiled': the nodes' backoff streams are not one kind of numpy bit "
                               "generator")
        self._next_u32 = next_u32
        self._streams.append((state, backoff))  # (the generator held: the loop draws from its state)

    def _sync(self) -> None:
        """Rows for the nodes added since the last call: the loop's arrays grown, each node's MAC settings,
        power, cutoff range and backoff stream; the kept links dropped (a sender's range may change)."""
        medium, network = self.medium, self.network
        n = len(medium._order)
        if n == self._nodes:
            return
        ids = medium.node_ids()
        self.states = np.array([state for state, _ in self._streams], np.uint64)
        configs = [network.node_config[node] for node in ids.tolist()]
        cap = max(c.queue_limit for c in configs)
        old = self._nodes

        def grown(a: np.ndarray, fill: float = 0) -> np.ndarray:
            out = np.full((n, *a.shape[1:]), fill, a.dtype)
            out[:old] = a[:old]
            return out

        self.heap, self.ev_t, self.ev_e, self.ev_s = grown(self.heap), grown(self.ev_t), grown(self.ev_e), grown(
            self.ev_s)
        self.phase, self.q_head, self.q_len = grown(self.phase), grown(self.q_head), grown(self.q_len)
        queue = np.zeros((n, max(cap, self.queue.shape[1]), 3))
        for row in range(old):  # (the ring laid out from its head)
            for k in range(int(self.q_len[row])):
                queue[row, k] = self.queue[row, (self.q_head[row] + k) % self.queue.shape[1]]
        self.queue, self.q_head[:] = queue, 0
        self.current = grown(self.current)
        self.nb, self.be, self.tries = grown(self.nb), grown(self.be), grown(self.tries)
        self.transmitted, self.deferrals, self.slot_of = grown(self.transmitted), grown(self.deferrals), grown(
            self.slot_of, -1)
        self.kind = np.array([CSMA if c.mac == "csma" else TINYOS2 for c in configs], np.int64)
        self.limit = np.array([c.queue_limit for c in configs], np.int64)
        self.min_be = np.array([c.min_be for c in configs], np.int64)
        self.max_be = np.array([c.max_be for c in configs], np.int64)
        self.max_csma = np.array([c.max_csma_backoffs for c in configs], np.int64)
        self.max_congestion = np.array([c.max_congestion_backoffs for c in configs], np.int64)
        self.tx_dbm = np.array([medium.nodes[i].tx_power_dbm + medium.nodes[i].tx_gain_db for i in ids.tolist()])
        self.cutoff_m = np.array([medium.cutoff_range_m(i) for i in ids.tolist()])
        self.link_n = np.full(n, -1, np.int64)  # (none kept: a sender's cutoff range may have changed)
        self.link_at = np.zeros(n, np.int64)
        self._pool_used = 0
        if n > self.tx_rows.shape[1]:  # (a transmission's receivers: at most every node)
            tx_rows = np.zeros((self.tx_rows.shape[0], n), np.int64)
            tx_rows[:, :self.tx_rows.shape[1]] = self.tx_rows
            self.tx_rows = tx_rows
        self._nodes = n
        self._arrays = None

    def clear(self, node: int) -> None:
        """Empty ``node``'s queue (``set_enabled``: a switched-off node's queue is flushed)."""
        self._sync()
        row = self.medium.row_of[node]
        cap = self.queue.shape[1]
        for k in range(int(self.q_len[row])):
            self.frames.pop(int(self.queue[row, (self.q_head[row] + k) % cap, 0]), None)
        self.q_len[row] = 0

    def enqueue(self, frame: Frame) -> bool:
        """``Mac.enqueue``: False when the queue is full (the network counts the ``host_drop``)."""
        self._sync()
        row = self.medium.row_of[frame.source]
        wake = self.phase[row] == IDLE
        e = next(self.env._eid) if wake else 0  # SimPy's id for the wake, as ``succeed`` would take it
        psdu = frame.psdu
        if not _enqueue(row, self.env.now, e, wake, frame.frame_id, psdu, phy.airtime_s(psdu), self.heap, self.counts,
                        self.ev_t, self.ev_e, self.ev_s, self.phase, self.queue, self.q_head, self.q_len, self.limit):
            return False
        self.frames[frame.frame_id] = frame
        self._arm()
        return True

    def enqueue_many(self, frames: list[Frame]) -> list[bool]:
        """``enqueue`` of each frame in turn, in one compiled call (a population's tick sends hundreds)."""
        self._sync()
        if not frames:
            return []
        row_of = self.medium.row_of
        rows = np.array([row_of[frame.source] for frame in frames], np.int64)
        table = np.empty((len(frames), 3))
        for k, frame in enumerate(frames):
            psdu = frame.psdu
            table[k] = frame.frame_id, psdu, phy.airtime_s(psdu)
        queued = np.zeros(len(frames), bool)
        env = self.env
        first = next(env._eid)
        taken = _enqueue_many(rows, env.now, first, table, self.heap, self.counts, self.ev_t, self.ev_e, self.ev_s,
                              self.phase, self.queue, self.q_head, self.q_len, self.limit, queued)
        env._eid = itertools.count(first + taken)  # (SimPy's counter, as ``taken`` calls of ``next`` leave it)
        kept = queued.tolist()
        for frame, ok in zip(frames, kept, strict=True):
            if ok:
                self.frames[frame.frame_id] = frame
        self._arm()
        return kept

    # --- SimPy -------------------------------------------------------------------------------------
    def _arm(self) -> None:
        """Make sure a SimPy event is queued at the loop's next event, with its time and id (so that SimPy
        puts it among its own events as it would the processes' event)."""
        if not self.counts[0]:
            return
        row = self.heap[0]
        key = (float(self.ev_t[row]), int(self.ev_e[row]))
        if self._armed and self._armed[0] <= key:
            return
        heapq.heappush(self._armed, key)
        event = simpy.Event(self.env)
        event._ok, event._value = True, None
        event.callbacks.append(self._pump)
        heapq.heappush(self.env._queue, (key[0], simpy.events.NORMAL, key[1], event))

    def _pump(self, event: simpy.Event) -> None:
        heapq.heappop(self._armed)  # (SimPy takes them in the order of their keys)
        self.run(next(self.env._eid))
        self._arm()

    def run(self, run_e: int) -> None:
        """Every event due before SimPy's next, then their results handed over."""
        self._sync()
        queue = self.env._queue
        limit = queue[0][:3] if queue else (math.inf, 0, 0)
        where = self.medium.positions()
        out = HandOver(self.records, self.record_t, self.copies, self.copy_rssi, self.copy_sinr, self.out_counts)
        while True:
            reach = self._reach(where)
            status, row = _run(*limit, run_e, *self._kept_arrays(), reach, out)
            if status == DONE:
                break
            if status == NEED_LINKS:
                self._keep_links(int(row), reach)
            elif status == NEED_ROOM:
                self._make_room()
            else:
                self._hand_over()
        self.medium._next_tx = int(self.on_air[2])
        self._hand_over()

    def _reach(self, where: np.ndarray) -> Reach:
        """Who hears whom at the positions ``where``: the cell grid where the medium would take it
        (``Medium._rows_in_range``), else a scan."""
        medium, c = self.medium, self.network.config
        ids = medium.node_ids()
        grid_min = medium.grid_min_nodes
        use_grid = grid_min is not None and len(ids) >= grid_min and where is medium._positions[1]
        if use_grid:
            grid = medium._grid_for(where)
            cells = (grid.order, grid.sorted_keys, int(grid.origin[0]), int(grid.origin[1]), grid.rows_per_column,
                     grid.cell_m)
        else:
            cells = (np.zeros(0, np.int64), np.zeros(0, np.int64), 0, 0, 1, 1.0)
        gains, _, any_gain = medium.rx_gains_db()
        if len(self._zeros_db) != len(ids):
            self._zeros_db = np.zeros(len(ids))
        return Reach(where, ids, use_grid, *cells, self.cutoff_m, self.tx_dbm, gains, any_gain,
                     10 * c.path_loss_exponent, c.reference_loss_db, c.reference_distance_m, medium.cutoff_mw,
                     self.link_rows, self.link_db, self.link_at, self.link_n, not self.network.shadowing.sigma_db,
                     self._zeros_db)

    def _kept_arrays(self) -> tuple[Events, MacArrays, AirArrays]:
        """The loop's arrays as its kernels take them, made again after they change (a node added, the on-air
        matrix grown): a run or a frame queued made them again each time at a cost of microseconds."""
        if self._arrays is None:
            self._arrays = (self._events(), self._mac(), self._air())
        return self._arrays

    def _events(self) -> Events:
        return Events(self.heap, self.counts, self.ev_t, self.ev_e, self.ev_s)

    def _mac(self) -> MacArrays:
        return MacArrays(self.phase, self.queue, self.q_head, self.q_len, self.limit, self.current, self.kind, self.nb,
                         self.be, self.tries, self.min_be, self.max_be, self.max_csma, self.max_congestion,
                         self.states, self._next_u32, self.transmitted, self.deferrals,
                         float(self.network.config.cca_threshold_dbm))

    def _air(self) -> AirArrays:
        m, c, r = self.medium, self.network.config, self.medium.rows
        return AirArrays(*m._heard, self.on_air, self.free_slots, self.slot_of, self.slot_tx,
                         self.tx_rows, self.tx_n, r["transmitting"], r["locked_tx"], r["power_mw"], r["last_s"],
                         r["start_s"], r["psdu"], r["log_success"], r["interfered"], r["min_sinr"], m.noise_mw,
                         INTERFERENCE_FLOOR_FACTOR * m.noise_mw, c.capture, c.capture_threshold_db,
                         c.sync_threshold_db, self.errors_state, self._next_double, self.network._bulk_counts,
                         self.totals)

    def _keep_links(self, row: int, reach: Reach) -> None:
        """Links kept for the loop: to every node (up to ``LINK_ROWS_MAX`` nodes), else to those within the
        sender's cutoff range plus ``LINK_MARGIN_M`` of where it stands (``Medium._links_near_db``'s rule);
        for ``row``, and with it for the senders that have none kept yet, those with a frame under way or
        queued first (the next to ask), until ``LINK_BATCH_PAIRS`` links are drawn (on the field the first
        second asks each of 10,000 senders in turn: one call draws them all; where every node hears every
        other, a few hundred). A link's value depends on its two ends only, so any set kept, drawn in any
        batch, gives the same values."""
        ids = self.medium.node_ids()
        waiting = np.flatnonzero(self.link_n < 0) if self.link_n[row] < 0 else np.zeros(0, np.int64)
        waiting = waiting[waiting != row]
        busy = (self.phase[waiting] != IDLE) | (self.q_len[waiting] > 0)
        senders = np.concatenate([[row], waiting[busy], waiting[~busy]]).astype(np.int64)
        drawn, start, size = 0, 0, max(1, LINK_BATCH_PAIRS // 8 // len(ids))
        while start < len(senders) and drawn < LINK_BATCH_PAIRS:
            batch = senders[start:start + size]
            start += size
            if len(ids) <= LINK_ROWS_MAX:
                near = np.tile(np.arange(len(ids), dtype=np.int64), len(batch))
                counts = np.full(len(batch), len(ids), np.int64)
            else:
                near, counts = _near(batch, LINK_MARGIN_M, reach)
            self._keep(batch, near, counts, self.network.shadowing.links_between_db(np.repeat(ids[batch], counts),
                                                                                     ids[near]))
            drawn += len(near)
            size = max(1, LINK_BATCH_PAIRS // 8 // max(1, int(counts.mean())))  # batches of an eighth of it

    def _keep(self, senders: np.ndarray, near: np.ndarray, counts: np.ndarray, values: np.ndarray) -> None:
        """Each sender's kept links: ``counts`` of ``near`` (rows, ascending) and ``values``, in turn, appended
        to the pools (compacted first, or grown, where they have no room)."""
        if self._pool_used + len(near) > len(self.link_rows):
            live = np.flatnonzero(self.link_n >= 0)
            needed = int(self.link_n[live].sum()) + len(near)
            pool_rows, pool_db = np.zeros(max(needed, 2 * len(self.link_rows)), np.int64), np.zeros(
                max(needed, 2 * len(self.link_rows)))
            at = 0
            for row, n, start in zip(live.tolist(), self.link_n[live].tolist(), self.link_at[live].tolist(),
                                     strict=True):
                pool_rows[at:at + n], pool_db[at:at + n] = self.link_rows[start:start + n], self.link_db[
                    start:start + n]
                self.link_at[row] = at
                at += n
            self.link_rows, self.link_db, self._pool_used = pool_rows, pool_db, at
        at = self._pool_used
        self.link_rows[at:at + len(near)], self.link_db[at:at + len(near)] = near, values
        self.link_at[senders] = at + np.cumsum(counts) - counts
        self.link_n[senders] = counts
        self._pool_used = at + len(near)

    def _make_room(self) -> None:
        """Room for one more transmission: twice the slots (at least 8, the new ones free) where every one is
        taken, and wider lists of what each row hears (``Medium._room_to_hear``) where one is full."""
        self._arrays = None
        self.medium._room_to_hear(np.arange(self._nodes))
        if self.on_air[1]:
            return
        old = len(self.slot_tx)
        slots = max(8, 2 * old)
        rows = np.zeros((slots, max(self._nodes, 1)), np.int64)
        rows[:old, :self.tx_rows.shape[1]] = self.tx_rows
        self.tx_rows = rows
        self.slot_tx = np.concatenate([self.slot_tx, np.zeros(slots - old, np.int64)])
        self.tx_n = np.concatenate([self.tx_n, np.zeros(slots - old, np.int64)])
        self.free_slots = np.zeros(slots, np.int64)  # (room for every slot; none was free)
        self.free_slots[:slots - old] = np.arange(slots - 1, old - 1, -1)  # the lowest taken first
        self.on_air[1] = slots - old

    def _hand_over(self) -> None:
        """What the run produced, to the network in order: each frame's intact copies (with its own end time)
        or its access failure; then the losses' totals. Where the copies go to the hosts as they are
        (``RadioNetwork._direct_receiver``), the run's receptions are counted in one call, and each frame's
        copies go to the receiver without ``_on_frames`` around them: to a ``frames_receiver``, the run's in one
        call (each frame's copies follow the last frame's in the buffers), after the access failures."""
        network = self.network
        records, count, copies = self.records, int(self.out_counts[0]), int(self.out_counts[1])
        receive_many = network._direct_receiver()
        if receive_many is not None and copies:
            received = network._bulk["received"]
            received += np.bincount(self.copies[:copies], minlength=len(received))
            network.fates[("data", "received")] += copies
        receive_frames = network.frames_receiver if receive_many is not None and hand_over_in_one_call else None
        ids = self.medium.node_ids()
        sizes, payloads, sources, times = [], [], [], []
        for (kind, frame_id, at, n), t_s in zip(records[:count].tolist(), self.record_t[:count].tolist(),
                                                strict=True):
            frame = self.frames.pop(frame_id)
            if kind == ACCESS_FAILED:
                network._on_sender_fate(frame, -1, "channel_access_failure")
            elif not n:
                continue
            elif receive_frames is not None:
                sizes.append(n)
                payloads.append(frame.payload)
                sources.append(frame.source)
                times.append(t_s)
            elif receive_many is not None:
                receive_many(ids[self.copies[at:at + n]], frame.payload, frame.source,
                             self.copy_rssi[at:at + n].copy(), t_s)
            else:
                network._on_frames(frame, self.copies[at:at + n].copy(), self.copy_rssi[at:at + n].copy(),
                                   self.copy_sinr[at:at + n].copy(), t_s)
        if sizes:
            receive_frames(ids[self.copies[:copies]], np.array(sizes, np.int64), payloads,
                           np.array(sources, np.int64), self.copy_rssi[:copies].copy(), np.array(times))
        self.out_counts[:] = 0
        for fate, total in zip(("busy", "collision", "noise"), self.totals.tolist(), strict=True):
            if total:
                network.fates[("data", fate)] += total
        self.totals[:] = 0


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first frame: a few frames among three nodes
    through every kernel, and the near links' query."""
    if not air_compiled.equals_numpy():
        return
    from radio.network import RadioNetwork

    env = simpy.Environment()
    streams: dict[str, np.random.Generator] = {}

    def stream(name: str) -> np.random.Generator:
        return streams.setdefault(name, np.random.default_rng(len(streams)))
    network = RadioNetwork(env, RadioConfig(), stream, mac_loop="compiled")
    for node in range(3):
        network.add_node(node, (0.3 * node, 0.0, 0.05))
    if network.loop is None:
        return

    def send() -> Any:
        for node in (0, 1, 2, 0):
            network.send(node, bytes(10))
            yield env.timeout(0.0005)
        network.send_many((1, 2), (bytes(5), bytes(7)), (BROADCAST, BROADCAST))
    env.process(send())
    env.run(0.1)
    loop = network.loop
    _near(np.array([0], np.int64), LINK_MARGIN_M, loop._reach(network.medium.positions()))
