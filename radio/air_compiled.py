"""The medium's signal sums and SINR segments (``radio.medium.Medium``), compiled.

On the 10,000-robot field about fifty transmissions are on the air at once,
and every start and end of one asks, at each of its fifty-odd receivers, the
sum of the signals there, closes that receiver's SINR segment and adds the
segment's bits to its log of success (annex E's fifteen exponentials each).
In numpy that is a Python loop over the transmissions on the air and some
thirty small array calls per event, about half of the field's wall time.
These loops do the same arithmetic on each node's list of the transmissions
on the air that reach it (ids and received powers, in start order,
``Medium._heard``; a transmission joins its receivers' lists at its start,
after their sums, and leaves them at its end, after theirs):

- a signal sum adds the transmissions in the order they started, as
  ``Medium._signal_mw`` does over every transmission on the air (the
  on-air matrix, ``Medium._air_mw``, a row per node, a column per
  transmission); those a list leaves out add exact zeros there (a
  transmission that cannot reach a receiver has 0.0 there, and x + 0.0 is
  x), so the sums are the same. Reading a row of the matrix cost a cache
  line per eight transmissions on the air, about fifty on the field (8 MB of
  matrix); a list holds the few that reach its node (the field's steady
  state 1.1x with the compiled MAC loop, trees side by side);
- annex E's BER is ``phy.oqpsk_ber``'s: each term (-1)^k C(16,k) times
  ``exp``, the fifteen terms summed in numpy's pairwise order (eight partial
  sums of one term, added pairwise, then the last seven one by one), 0 from
  ``phy.BER_ZERO_SINR`` on, clipped to [0, 0.5]; then ``log1p``;
- every decibel is ``10 * log10``, and RSSI numpy's ``round`` (half to even).

A frame's start is one call (``begin``: segments closed, fates, locks, the
lost receivers grouped by fate) and so is its end (``end``, then
``sort_out`` after the error draws): on the field a transmission's glue of
small numpy calls between the loops cost more than the loops (the
10,000-robot field of ``bench/scale.py`` 1.2-1.3x, in side-by-side runs).
Where there are no board offsets or fading (the field, the table),
``arrive`` takes the links, received powers and the start in one call
instead of three and the medium's Python between them (a sender's links
drawn first where they are not kept yet).

numpy evaluates ``exp``, ``log10`` and ``log1p`` of float64 with the C
library's functions on this machine's SIMD level (AVX2), and so does the
compiled code; on a CPU where numpy has its own AVX-512 versions the floats
could differ in the last bit. So ``equals_numpy`` compares the two on a fixed
sample before the medium uses the kernels, and the medium keeps numpy's path
where they differ: the same bytes on any machine. Tested against the numpy
path bit for bit (``tests/test_radio_medium.py``). Only the annex-E error
model runs here; ``cc2420`` (TOSSIM's curve) keeps numpy's path.
"""

from __future__ import annotations

import math

import numpy as np

from radio import phy

enabled = True
"""Whether new mediums run these kernels (where ``equals_numpy``); benchmarks turn it off."""
one_call = True
"""Whether a frame's links, received powers and start run as one call (``arrive``) where they can, rather
than one call each; benchmarks turn it off (the same floats either way)."""

COEFFICIENTS = phy._SIGN * phy._BINOM
"""(-1)^k C(16, k), k = 2..16, as ``phy._annex_e_ber`` multiplies them."""
RATES = 1.0 / phy._K - 1.0
"""1/k - 1, k = 2..16, as ``phy._annex_e_ber`` computes them."""

BUSY, COLLISION, NOISE = 1, 2, 3
"""``begin``'s codes of a receiver's loss at a frame's start."""

_compiled = False
_equal: bool | None = None


def _log_success(sinr: float, bits: float, coefficients: np.ndarray, rates: np.ndarray,
                 zero_sinr: float) -> float:
    """``Medium._log_success`` (annex E) for one segment."""
    g = max(sinr, 0.0)
    ber = 0.0
    if not g >= zero_sinr:
        scaled = 20.0 * g
        terms = np.empty(15)
        for k in range(15):
            terms[k] = coefficients[k] * math.exp(scaled * rates[k])
        total = ((terms[0] + terms[1]) + (terms[2] + terms[3])) + ((terms[4] + terms[5]) + (terms[6] + terms[7]))
        for k in range(8, 15):
            total += terms[k]
        ber = min(max(((8.0 / 15.0) * (1.0 / 16.0)) * total, 0.0), 0.5)
    if ber >= 1.0:
        return -math.inf
    return bits * math.log1p(-ber)


def _signals_mw(row: int, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray, without: int) -> float:
    """The signals heard at ``row`` (its list of the transmissions on the air that reach it, in start order),
    summed in that order, but for transmission ``without`` (-1: none)."""
    signals = 0.0
    for q in range(heard_n[row]):
        if heard_tx[row, q] != without:
            signals += heard_mw[row, q]
    return signals


def _hear(rows: np.ndarray, p_mw: np.ndarray, tx_id: int, heard_n: np.ndarray, heard_tx: np.ndarray,
          heard_mw: np.ndarray) -> None:
    """Transmission ``tx_id`` joins the lists of ``rows`` (the last on the air: the lists stay in start
    order). The medium has made room (``Medium._room_to_hear``)."""
    for k in range(len(rows)):
        row = rows[k]
        n = heard_n[row]
        heard_tx[row, n], heard_mw[row, n] = tx_id, p_mw[k]
        heard_n[row] = n + 1


def _unhear(rows: np.ndarray, tx_id: int, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray) -> None:
    """Transmission ``tx_id`` leaves the lists of ``rows``, the others closing up in order."""
    for k in range(len(rows)):
        row = rows[k]
        n = heard_n[row]
        q = 0
        while q < n and heard_tx[row, q] != tx_id:
            q += 1
        if q == n:
            continue
        for j in range(q, n - 1):
            heard_tx[row, j], heard_mw[row, j] = heard_tx[row, j + 1], heard_mw[row, j + 1]
        heard_n[row] = n - 1


def _close(rows: np.ndarray, now: float, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray,
           locked_tx: np.ndarray, last_s: np.ndarray, start_s: np.ndarray, power_mw: np.ndarray,
           interfered: np.ndarray, min_sinr: np.ndarray, log_success: np.ndarray, noise_mw: float,
           floor_mw: float, preamble_s: float, bit_s: float, coefficients: np.ndarray, rates: np.ndarray,
           zero_sinr: float) -> None:
    for k in range(len(rows)):
        row = rows[k]
        mine = locked_tx[row]
        if mine < 0:
            continue
        start = max(last_s[row], start_s[row] + preamble_s)
        if now > start:
            signals = _signals_mw(row, heard_n, heard_tx, heard_mw, mine)
            if signals > floor_mw:
                interfered[row] = True
            sinr = power_mw[row] / (noise_mw + signals)
            min_sinr[row] = min(min_sinr[row], sinr)
            log_success[row] += _log_success(sinr, (now - start) / bit_s, coefficients, rates, zero_sinr)
        last_s[row] = max(last_s[row], now)


def _start(rows: np.ndarray, p_mw: np.ndarray, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray,
           transmitting: np.ndarray, locked_tx: np.ndarray, locked_power_mw: np.ndarray, noise_mw: float,
           floor_mw: float, capture: bool, capture_db: float, sync_db: float) -> tuple:
    n = len(rows)
    interference, sinr_db = np.empty(n), np.empty(n)
    busy, lost, collided = np.zeros(n, np.bool_), np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    take, lock = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
    for k in range(n):
        row = rows[k]
        signals = _signals_mw(row, heard_n, heard_tx, heard_mw, -1)
        interference[k] = signals
        sinr_db[k] = 10 * math.log10(p_mw[k] / (noise_mw + signals))
        sending = transmitting[row]
        locked = locked_tx[row] >= 0 and not sending
        take[k] = capture and locked and 10 * math.log10(p_mw[k] / locked_power_mw[row]) >= capture_db
        idle = not sending and (not locked or take[k])
        lock[k] = idle and sinr_db[k] >= sync_db
        lost[k] = idle and not lock[k]
        busy[k] = sending or (locked and not take[k])
        collided[k] = lost[k] and signals > floor_mw
    return interference, sinr_db, busy, lost, collided, take, lock


def _lock(rows: np.ndarray, lock: np.ndarray, p_mw: np.ndarray, interference: np.ndarray, tx_id: int, now: float,
          psdu: int, floor_mw: float, locked_tx: np.ndarray, power_mw: np.ndarray, last_s: np.ndarray,
          start_s: np.ndarray, psdus: np.ndarray, log_success: np.ndarray, interfered: np.ndarray,
          min_sinr: np.ndarray) -> None:
    for k in range(len(rows)):
        if lock[k]:
            row = rows[k]
            locked_tx[row], power_mw[row] = tx_id, p_mw[k]
            last_s[row] = start_s[row] = now
            psdus[row], log_success[row] = psdu, 0.0
            interfered[row], min_sinr[row] = interference[k] > floor_mw, math.inf


def _finish(rows: np.ndarray, tx_id: int, locked_tx: np.ndarray, power_mw: np.ndarray, min_sinr: np.ndarray,
            log_success: np.ndarray, interfered: np.ndarray, noise_mw: float) -> tuple:
    """The rows locked onto ``tx_id`` (now unlocked), the probability each receives it, RSSI, SINR (dB) and
    whether interference lifted its floor."""
    n = 0
    mine = np.empty(len(rows), np.int64)
    for k in range(len(rows)):
        if locked_tx[rows[k]] == tx_id:
            mine[n] = rows[k]
            n += 1
    mine = mine[:n]
    success, sinr_db = np.empty(n), np.empty(n)
    rssi_db, hit = np.empty(n), np.empty(n, np.bool_)
    for k in range(n):
        row = mine[k]
        success[k] = math.exp(log_success[row])
        power = power_mw[row]
        sinr = min_sinr[row] if min_sinr[row] < math.inf else power / noise_mw
        rssi_db[k] = 10 * math.log10(power)
        sinr_db[k] = 10 * math.log10(sinr)
        hit[k] = interfered[row]
        locked_tx[row] = -1
    return mine, success, np.rint(rssi_db).astype(np.int64), sinr_db, hit


def _heard(rows: np.ndarray, d_m: np.ndarray, tx_dbm: float, loss_per_decade_db: float, reference_loss_db: float,
           reference_distance_m: float, links_db: np.ndarray, board_db: float, boards_db: np.ndarray,
           has_boards: bool, gains_db: np.ndarray, any_gain: bool, fading_draws: np.ndarray, fading_sigma_db: float,
           fading: bool, cutoff_mw: float) -> tuple:
    n = rows.shape[0]
    kept_rows, kept_mw = np.empty(n, np.int64), np.empty(n)
    m = 0
    for k in range(n):
        loss = reference_loss_db + loss_per_decade_db * math.log10(max(d_m[k], 0.01) / reference_distance_m)
        power = tx_dbm - loss
        power += (links_db[k] + board_db) + (boards_db[k] if has_boards else 0.0)
        if any_gain:
            power += gains_db[rows[k]]
        if fading:
            power += fading_sigma_db * fading_draws[k]
        mw = 10.0 ** (power / 10)
        if mw >= cutoff_mw:
            kept_rows[m], kept_mw[m] = rows[k], mw
            m += 1
    return kept_rows[:m], kept_mw[:m]


def _kept_links(kept_rows: np.ndarray, kept_db: np.ndarray, rows: np.ndarray) -> tuple:
    """``Medium._links_near_db``'s lookup: the kept values at ``rows`` (ascending), if every row is kept."""
    out = np.empty(rows.shape[0])
    q = 0
    for k in range(rows.shape[0]):
        while q < kept_rows.shape[0] and kept_rows[q] < rows[k]:
            q += 1
        if q == kept_rows.shape[0] or kept_rows[q] != rows[k]:
            return out, False
        out[k] = kept_db[q]
    return out, True


def _grouped(rows: np.ndarray, codes: np.ndarray, groups: int) -> tuple:
    """``rows`` grouped by their code (1 .. ``groups``; 0: in no group), each group in the order of ``rows``,
    and where each group starts and ends (group g: ``bounds[g - 1]:bounds[g]``)."""
    bounds = np.zeros(groups + 1, np.int64)
    for k in range(len(rows)):
        if codes[k]:
            bounds[codes[k]] += 1
    for g in range(1, groups + 1):
        bounds[g] += bounds[g - 1]
    out, at = np.empty(bounds[groups], np.int64), bounds[:groups].copy()
    for k in range(len(rows)):
        g = codes[k]
        if g:
            out[at[g - 1]] = rows[k]
            at[g - 1] += 1
    return out, bounds[1:]


def _begin(rows: np.ndarray, p_mw: np.ndarray, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray,
           transmitting: np.ndarray, locked_tx: np.ndarray, power_mw: np.ndarray, last_s: np.ndarray,
           start_s: np.ndarray, psdus: np.ndarray, log_success: np.ndarray, interfered: np.ndarray,
           min_sinr: np.ndarray, tx_id: int, now: float, psdu: int, noise_mw: float, floor_mw: float, capture: bool,
           capture_db: float, sync_db: float, preamble_s: float, bit_s: float, coefficients: np.ndarray,
           rates: np.ndarray, zero_sinr: float) -> tuple:
    _close(rows, now, heard_n, heard_tx, heard_mw, locked_tx, last_s, start_s, power_mw, interfered, min_sinr,
           log_success, noise_mw, floor_mw, preamble_s, bit_s, coefficients, rates, zero_sinr)
    interference, sinr_db, busy, lost, collided, take, lock = _start(
        rows, p_mw, heard_n, heard_tx, heard_mw, transmitting, locked_tx, power_mw, noise_mw, floor_mw, capture,
        capture_db, sync_db)
    codes = np.zeros(len(rows), np.int64)
    taken = False
    for k in range(len(rows)):
        if busy[k]:
            codes[k] = BUSY
        elif collided[k]:
            codes[k] = COLLISION
        elif lost[k]:
            codes[k] = NOISE
        taken = taken or take[k]
    if not taken:
        _lock(rows, lock, p_mw, interference, tx_id, now, psdu, floor_mw, locked_tx, power_mw, last_s, start_s,
              psdus, log_success, interfered, min_sinr)
    _hear(rows, p_mw, tx_id, heard_n, heard_tx, heard_mw)
    lost_rows, bounds = _grouped(rows, codes, 3)
    return codes, take, taken, sinr_db, interference, lock, lost_rows, bounds


def _arrive(rows: np.ndarray, d_m: np.ndarray, kept_rows: np.ndarray, kept_db: np.ndarray, by_row: bool,
            tx_dbm: float, loss_per_decade_db: float, reference_loss_db: float, reference_distance_m: float,
            board_db: float, gains_db: np.ndarray, any_gain: bool, cutoff_mw: float, heard_n: np.ndarray,
            heard_tx: np.ndarray, heard_mw: np.ndarray, transmitting: np.ndarray, locked_tx: np.ndarray,
            power_mw: np.ndarray, last_s: np.ndarray, start_s: np.ndarray, psdus: np.ndarray,
            log_success: np.ndarray, interfered: np.ndarray, min_sinr: np.ndarray, tx_id: int, now: float,
            psdu: int, noise_mw: float, floor_mw: float, capture: bool, capture_db: float, sync_db: float,
            preamble_s: float, bit_s: float, coefficients: np.ndarray, rates: np.ndarray, zero_sinr: float) -> tuple:
    """The links (``kept_db`` by row, or looked up in ``kept_rows``), ``_heard`` without board offsets or
    fading, then ``_begin`` on the rows heard; nothing is done (False) if a link is not kept."""
    if by_row:
        links = np.empty(rows.shape[0])
        for k in range(rows.shape[0]):
            links[k] = kept_db[rows[k]]
        found = True
    else:
        links, found = _kept_links(kept_rows, kept_db, rows)
    no_floats = np.zeros(0)
    if not found:
        heard, p_mw = np.zeros(0, np.int64), no_floats
    else:
        heard, p_mw = _heard(rows, d_m, tx_dbm, loss_per_decade_db, reference_loss_db, reference_distance_m, links,
                             board_db, no_floats, False, gains_db, any_gain, no_floats, 0.0, False, cutoff_mw)
    _, take, taken, _, interference, lock, lost, bounds = _begin(
        heard, p_mw, heard_n, heard_tx, heard_mw, transmitting, locked_tx, power_mw, last_s, start_s, psdus,
        log_success, interfered, min_sinr, tx_id, now, psdu, noise_mw, floor_mw, capture, capture_db, sync_db,
        preamble_s, bit_s, coefficients, rates, zero_sinr)  # (on no rows: nothing)
    return found, heard, p_mw, take, taken, interference, lock, lost, bounds


def _end(rows: np.ndarray, tx_id: int, heard_n: np.ndarray, heard_tx: np.ndarray, heard_mw: np.ndarray, now: float,
         locked_tx: np.ndarray,
         last_s: np.ndarray, start_s: np.ndarray, power_mw: np.ndarray,
         interfered: np.ndarray, min_sinr: np.ndarray, log_success: np.ndarray, noise_mw: float, floor_mw: float,
         preamble_s: float, bit_s: float, coefficients: np.ndarray, rates: np.ndarray, zero_sinr: float) -> tuple:
    _close(rows, now, heard_n, heard_tx, heard_mw, locked_tx, last_s, start_s, power_mw, interfered, min_sinr,
           log_success, noise_mw, floor_mw, preamble_s, bit_s, coefficients, rates, zero_sinr)
    out = _finish(rows, tx_id, locked_tx, power_mw, min_sinr, log_success, interfered, noise_mw)
    _unhear(rows, tx_id, heard_n, heard_tx, heard_mw)
    return out


def _sort_out(mine: np.ndarray, ok: np.ndarray, hit: np.ndarray, rssi_dbm: np.ndarray, sinr_db: np.ndarray) -> tuple:
    """The rows that received the frame intact, their RSSI and SINR, and the others grouped by fate
    (collision, then noise)."""
    n = 0
    for k in range(len(mine)):
        if ok[k]:
            n += 1
    rows, rssi, sinr = np.empty(n, np.int64), np.empty(n, np.int64), np.empty(n)
    codes = np.zeros(len(mine), np.int64)
    m = 0
    for k in range(len(mine)):
        if ok[k]:
            rows[m], rssi[m], sinr[m] = mine[k], rssi_dbm[k], sinr_db[k]
            m += 1
        else:
            codes[k] = 1 if hit[k] else 2
    lost, bounds = _grouped(mine, codes, 2)
    return rows, rssi, sinr, lost, bounds


def _compile() -> None:
    global _log_success, _signals_mw, _hear, _unhear, _close, _start, _lock, _finish, _sample, _milliwatts
    global _heard, _kept_links
    global _grouped, _begin, _arrive, _end, _sort_out, _compiled
    from numba import njit

    _log_success = njit(cache=True)(_log_success)  # first: the loops below call these by their global names
    _signals_mw, _hear, _unhear = (njit(cache=True)(f) for f in (_signals_mw, _hear, _unhear))
    _close = njit(cache=True)(_close)
    _start, _lock, _finish, _sample = (njit(cache=True)(f) for f in (_start, _lock, _finish, _sample))
    _heard, _kept_links, _milliwatts = (njit(cache=True)(f) for f in (_heard, _kept_links, _milliwatts))
    _grouped = njit(cache=True)(_grouped)
    _begin, _end, _sort_out = (njit(cache=True)(f) for f in (_begin, _end, _sort_out))
    _arrive = njit(cache=True)(_arrive)
    _compiled = True


def energy_mw(row: int, heard: tuple[np.ndarray, np.ndarray, np.ndarray]) -> float:
    """The signals heard at ``row``, summed in start order (``Medium.energy_dbm`` without the noise); ``heard``:
    each row's list of the transmissions on the air that reach it (``Medium._heard``)."""
    if not _compiled:
        _compile()
    return _signals_mw(row, *heard, -1)


def begin(rows: np.ndarray, p_mw: np.ndarray, heard: tuple[np.ndarray, np.ndarray, np.ndarray],
          state: dict[str, np.ndarray], tx_id: int, now: float, psdu: int, noise_mw: float, floor_mw: float,
          capture: bool, capture_db: float, sync_db: float) -> tuple:
    """Transmission ``tx_id`` reaches ``rows`` (powers ``p_mw``) of the medium's row ``state``: each locked
    row's SINR segment closes (``Medium._close_segments``), then each row is busy, lost, taken from another
    frame (capture) or locks onto it. Returns each row's loss (``BUSY``, ``COLLISION``, ``NOISE``; 0: none),
    which rows are taken, whether any is, the SINR (dB), the interference, which rows lock, and the lost rows
    grouped by loss with the end of each group. The rows lock here unless one was taken: the frame it was
    taken from must be reported lost first, and then ``lock`` locks them."""
    if not _compiled:
        _compile()
    return _begin(rows, p_mw, *heard, state["transmitting"], state["locked_tx"], state["power_mw"],
                  state["last_s"], state["start_s"], state["psdu"], state["log_success"], state["interfered"],
                  state["min_sinr"], tx_id, now, psdu, noise_mw, floor_mw, capture, capture_db, sync_db,
                  phy.PREAMBLE_BYTES * phy.BYTE_S, 1.0 / phy.BIT_RATE_BPS, COEFFICIENTS, RATES, phy.BER_ZERO_SINR)


def arrive(rows: np.ndarray, d_m: np.ndarray, links: tuple[np.ndarray, np.ndarray, bool], tx_dbm: float, config,
           board_db: float, gains_db: tuple[np.ndarray, bool], cutoff_mw: float,
           heard: tuple[np.ndarray, np.ndarray, np.ndarray], state: dict[str, np.ndarray], tx_id: int, now: float,
           psdu: int, noise_mw: float, floor_mw: float) -> tuple | None:
    """``heard`` then ``begin`` in one call, for a medium without board offsets or fading: transmission
    ``tx_id`` from a sender putting out ``tx_dbm`` reaches the ``rows`` in range (distances ``d_m``) with the
    links ``links``: (rows, values, False), the values at those rows (ascending), or (unused, values, True), a
    value for every row. Returns the rows heard and their powers, then ``begin``'s take, taken, interference,
    lock, lost rows and bounds; None, with nothing changed, where a row's link is not among ``links``."""
    if not _compiled:
        _compile()
    c = config
    found, *out = _arrive(rows, d_m, *links, tx_dbm, 10 * c.path_loss_exponent, c.reference_loss_db,
                          c.reference_distance_m, board_db, *gains_db, cutoff_mw, *heard,
                          state["transmitting"], state["locked_tx"], state["power_mw"], state["last_s"],
                          state["start_s"], state["psdu"], state["log_success"], state["interfered"],
                          state["min_sinr"], tx_id, now, psdu, noise_mw, floor_mw, c.capture, c.capture_threshold_db,
                          c.sync_threshold_db, phy.PREAMBLE_BYTES * phy.BYTE_S, 1.0 / phy.BIT_RATE_BPS, COEFFICIENTS,
                          RATES, phy.BER_ZERO_SINR)
    return out if found else None


def lock(rows: np.ndarray, which: np.ndarray, p_mw: np.ndarray, interference: np.ndarray, tx_id: int, now: float,
         psdu: int, floor_mw: float, state: dict[str, np.ndarray]) -> None:
    """The ``which`` of ``rows`` lock onto transmission ``tx_id``."""
    if not _compiled:
        _compile()
    _lock(rows, which, p_mw, interference, tx_id, now, psdu, floor_mw, state["locked_tx"], state["power_mw"],
          state["last_s"], state["start_s"], state["psdu"], state["log_success"], state["interfered"],
          state["min_sinr"])


def end(rows: np.ndarray, tx_id: int, heard: tuple[np.ndarray, np.ndarray, np.ndarray], now: float,
        state: dict[str, np.ndarray], noise_mw: float, floor_mw: float) -> tuple:
    """Transmission ``tx_id`` ends at ``rows``: each locked row's segment closes with it still on the air, it
    leaves the lists of what ``rows`` hear, and then ``_finish``."""
    if not _compiled:
        _compile()
    return _end(rows, tx_id, *heard, now, state["locked_tx"], state["last_s"],
                state["start_s"], state["power_mw"], state["interfered"], state["min_sinr"], state["log_success"],
                noise_mw, floor_mw, phy.PREAMBLE_BYTES * phy.BYTE_S, 1.0 / phy.BIT_RATE_BPS, COEFFICIENTS, RATES,
                phy.BER_ZERO_SINR)


def sort_out(mine: np.ndarray, ok: np.ndarray, hit: np.ndarray, rssi_dbm: np.ndarray, sinr_db: np.ndarray) -> tuple:
    """After ``end`` and the error draws: the rows that received the frame (``ok``), their RSSI and SINR, the
    rest grouped by fate (collision where interference lifted the floor, ``hit``; else noise) and the end of
    each group."""
    if not _compiled:
        _compile()
    return _sort_out(mine, ok, hit, rssi_dbm, sinr_db)


def heard(rows: np.ndarray, d_m: np.ndarray, tx_dbm: float, config, links_db: np.ndarray, board_db: float,
          boards_db: np.ndarray | None, gains_db: tuple[np.ndarray, bool], fading_draws: np.ndarray | None,
          cutoff_mw: float) -> tuple[np.ndarray, np.ndarray]:
    """``Medium.received_power_dbm`` in milliwatts (``phy.db_to_mw``), at the ``rows`` at distances ``d_m``
    from a sender putting out ``tx_dbm``, and of those the rows and powers at least ``cutoff_mw``:
    path loss (``phy.path_loss_db``), then the links, board offsets, receive gains and fading added in the
    medium's order. ``config``: the ``RadioConfig``."""
    if not _compiled:
        _compile()
    empty = np.zeros(0)
    return _heard(rows, d_m, tx_dbm, 10 * config.path_loss_exponent, config.reference_loss_db,
                  config.reference_distance_m, links_db, board_db, empty if boards_db is None else boards_db,
                  boards_db is not None, *gains_db, empty if fading_draws is None else fading_draws,
                  config.fading_sigma_db, fading_draws is not None, cutoff_mw)


def kept_links(kept_rows: np.ndarray, kept_db: np.ndarray, rows: np.ndarray) -> np.ndarray | None:
    """The values of ``kept_db`` (by ``kept_rows``, ascending) at ``rows`` (ascending), or None if a row
    is not kept."""
    if not _compiled:
        _compile()
    values, found = _kept_links(kept_rows, kept_db, rows)
    return values if found else None


def _sample(sinr: np.ndarray, bits: np.ndarray, coefficients: np.ndarray, rates: np.ndarray,
            zero_sinr: float) -> tuple:
    n = len(sinr)
    log_success, success, decibels = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        log_success[k] = _log_success(sinr[k], bits[k], coefficients, rates, zero_sinr)
        success[k] = math.exp(log_success[k])
        decibels[k] = 10 * math.log10(sinr[k])
    return log_success, success, decibels


def _milliwatts(dbm: np.ndarray) -> np.ndarray:
    out = np.empty(dbm.shape[0])
    for k in range(dbm.shape[0]):
        out[k] = 10.0 ** (dbm[k] / 10)
    return out


def equals_numpy() -> bool:
    """Whether the kernels' ``exp``, ``log10``, ``log1p``, powers of 10 and BER give numpy's floats on this
    machine (checked once, on SINRs from -30 to 25 dB, annex E's zero and the floats next to it, distances
    from 1 cm to 300 m, powers from -250 to 30 dBm)."""
    global _equal
    if _equal is None:
        if not _compiled:
            _compile()
        sinr = np.concatenate([10 ** (np.linspace(-30.0, 25.0, 4001) / 10),
                               np.nextafter(phy.BER_ZERO_SINR, [-np.inf, np.inf]), [phy.BER_ZERO_SINR],
                               np.linspace(0.01, 300.0, 4001)])  # and distances, for the path loss
        bits = np.linspace(1.0, 1016.0, len(sinr))
        dbm = np.linspace(-250.0, 30.0, len(sinr))
        ber = phy.oqpsk_ber(sinr)
        log_success = np.where(ber >= 1, -math.inf, bits * np.log1p(-ber))
        compiled = (*_sample(sinr, bits, COEFFICIENTS, RATES, phy.BER_ZERO_SINR), _milliwatts(dbm))
        numpy = (log_success, np.exp(log_success), 10 * np.log10(sinr), phy.db_to_mw(dbm))
        _equal = all(a.tobytes() == b.tobytes() for a, b in zip(compiled, numpy, strict=True))
    return _equal


def warm() -> None:
    """Compile, or load from the cache, now rather than at the first transmission: the check, then every
    kernel through a few frames between three nodes (the types a medium passes them), and the kept links."""
    if not equals_numpy():
        return
    import simpy

    from radio.config import RadioConfig
    from radio.network import RadioNetwork

    env = simpy.Environment()
    streams: dict[str, np.random.Generator] = {}
    network = RadioNetwork(env, RadioConfig(fading_sigma_db=1.0, board_sigma_db=1.0, rx_gain_db=-1.0),
                           lambda name: streams.setdefault(name, np.random.default_rng(len(streams))))
    for node in range(3):
        network.add_node(node, (0.3 * node, 0.0, 0.05))

    plain = RadioNetwork(env, RadioConfig(), lambda name: streams.setdefault(name, np.random.default_rng(len(streams))))
    for node in range(3):
        plain.add_node(node, (0.3 * node, 0.0, 0.05))

    def send() -> object:
        for node in (0, 1, 2, 0):
            network.send(node, bytes(10))
            plain.send(node, bytes(10))  # (no board offsets or fading: its frames run ``arrive``)
            yield env.timeout(0.0005)
    env.process(send())
    env.run(0.1)
    kept_links(np.arange(3, dtype=np.int64), np.zeros(3), np.arange(2, dtype=np.int64))
