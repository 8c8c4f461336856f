"""The 2.4 GHz O-QPSK PHY of IEEE 802.15.4: air time, path loss, noise, bit and packet errors.

Sources: IEEE 802.15.4-2006 (timing constants, annex E BER), ns-3 ``lr-wpan``
(noise floor, the -5 dB sync threshold, counting the bits after the
preamble), TOSSIM ``CpmModelC.nc`` (empirical CC2420 curve), the CC2420
datasheet and Contiki's ``cc2420.c`` (PA_LEVEL table, RSSI offset).
"""

from __future__ import annotations

import math

import numpy as np

# --- timing ---------------------------------------------------------------------
BIT_RATE_BPS = 250_000
SYMBOL_S = 16e-6
BYTE_S = 32e-6
PREAMBLE_BYTES = 4
SHR_PHR_BYTES = 6  # preamble 4 + SFD 1 + PHR 1
MAX_PSDU_BYTES = 127  # aMaxPHYPacketSize
MAC_HEADER_BYTES = 9  # frame control 2, sequence 1, dest PAN 2, dest 2, source 2 (short addresses, PAN-id compression)
FCS_BYTES = 2
MAX_PAYLOAD_BYTES = MAX_PSDU_BYTES - MAC_HEADER_BYTES - FCS_BYTES  # 116
ACK_PSDU_BYTES = 5  # frame control 2, sequence 1, FCS 2
TURNAROUND_S = 12 * SYMBOL_S  # aTurnaroundTime
UNIT_BACKOFF_S = 20 * SYMBOL_S  # aUnitBackoffPeriod
CCA_S = 8 * SYMBOL_S
ACK_WAIT_S = 54 * SYMBOL_S  # macAckWaitDuration (aUnitBackoffPeriod + aTurnaroundTime + SHR + 6 symbols)

# --- the CC2420 -----------------------------------------------------------------
CC2420_PA_LEVEL_DBM = {31: 0.0, 27: -1.0, 23: -3.0, 19: -5.0, 15: -7.0, 11: -10.0, 7: -15.0, 3: -25.0}
CC2420_SENSITIVITY_DBM = -95.0
CC2420_RSSI_OFFSET_DB = -45.0  # RSSI dBm = RSSI_VAL - 45
BOLTZMANN_J_K = 1.3803e-23  # the value ns-3 uses
NOISE_TEMPERATURE_K = 290.0
CHANNEL_BANDWIDTH_HZ = 5e6


def psdu_bytes(payload_bytes: int) -> int:
    return MAC_HEADER_BYTES + payload_bytes + FCS_BYTES


def airtime_s(psdu: int) -> float:
    """Time on air of a PPDU carrying ``psdu`` bytes: (6 + PSDU) bytes at 32 us."""
    return (SHR_PHR_BYTES + psdu) * BYTE_S


def thermal_noise_dbm(noise_figure_db: float = 0.0) -> float:
    """kT over the 5 MHz channel (-106.99 dBm at 290 K), plus the receiver's noise figure."""
    return 10 * math.log10(BOLTZMANN_J_K * NOISE_TEMPERATURE_K * CHANNEL_BANDWIDTH_HZ * 1000) + noise_figure_db


def path_loss_db(distance_m, exponent: float = 3.0, reference_loss_db: float = 46.68,
                 reference_distance_m: float = 1.0):
    """Log-distance path loss; distances below 1 cm are clamped (the near field is not modelled)."""
    d = np.maximum(np.asarray(distance_m, float), 0.01)
    return reference_loss_db + 10 * exponent * np.log10(d / reference_distance_m)


_K = np.arange(2, 17)
_BINOM = np.array([math.comb(16, int(k)) for k in _K], float)
_SIGN = np.where(_K % 2 == 0, 1.0, -1.0)


BER_ZERO_SINR = 80.0
"""From this linear SINR (19 dB) on, every term of the annex-E sum is exp(-800) or smaller, which is 0.0 in
floats: the BER is exactly 0 and the terms need not be computed (on a dense table most receivers are there)."""


def oqpsk_ber(sinr_linear):
    """IEEE 802.15.4-2006 annex E: BER = 8/15 * 1/16 * sum_{k=2}^{16} (-1)^k C(16,k) exp(20 g (1/k - 1)).

    ``g`` is the linear SINR. The terms shrink with k, so the alternating sum is
    well conditioned for g >= 0; it is clipped to [0, 0.5] for g < 0 (SINR
    below 0 in linear terms is impossible; tiny negative rounding is not).
    The sum is evaluated only where ``g < BER_ZERO_SINR``: elsewhere it is
    exactly 0, and each element's sum does not depend on the others.
    """
    g = np.maximum(np.asarray(sinr_linear, float), 0.0)
    weak = ~(g >= BER_ZERO_SINR)  # NaN stays in the sum, as before
    if weak.all():
        return _annex_e_ber(g)
    ber = np.zeros(g.shape)
    if weak.any():
        ber[weak] = _annex_e_ber(g[weak])
    return ber


def _annex_e_ber(g: np.ndarray) -> np.ndarray:
    terms = _SIGN * _BINOM * np.exp(20.0 * g[..., None] * (1.0 / _K - 1.0))
    ber = (8.0 / 15.0) * (1.0 / 16.0) * terms.sum(axis=-1)
    return np.clip(ber, 0.0, 0.5)


_TERMS = [(float(sign * binom), 20.0 * (1.0 / k - 1.0)) for sign, binom, k in zip(_SIGN, _BINOM, _K, strict=True)]


def oqpsk_ber_scalar(sinr_linear: float) -> float:
    """``oqpsk_ber`` for one SINR, in plain floats: the reference medium evaluates it once per receiver
    and interference change, where numpy's per-call overhead was a third of a 1,000-robot radio run.
    Equal to ``oqpsk_ber`` to about 1e-16 absolute (float sums in another order; tested)."""
    g = max(sinr_linear, 0.0)
    total = 0.0
    for coefficient, rate in _TERMS:
        total += coefficient * math.exp(rate * g)
    return min(max((8.0 / 15.0) * (1.0 / 16.0) * total, 0.0), 0.5)


def packet_success_prob(sinr_db, psdu: int):
    """(1 - BER)^N over the bits after the preamble (SFD, PHR and PSDU), as ns-3 and INET count."""
    bits = (SHR_PHR_BYTES - PREAMBLE_BYTES + psdu) * 8
    ber = oqpsk_ber(10 ** (np.asarray(sinr_db, float) / 10))
    return np.exp(bits * np.log1p(-ber))


def sinr_for_success_db(success: float, psdu: int) -> float:
    """The SINR (dB) at which a PSDU of ``psdu`` bytes succeeds with probability ``success`` (bisection)."""
    lo, hi = -10.0, 20.0
    for _ in range(100):
        mid = (lo + hi) / 2
        if packet_success_prob(mid, psdu) < success:
            lo = mid
        else:
            hi = mid
    return (lo + hi) / 2


def noise_figure_for_sensitivity_db(sensitivity_dbm: float = CC2420_SENSITIVITY_DBM, psdu: int = 20,
                                    per: float = 0.01) -> float:
    """The noise figure that puts the annex-E curve's ``per`` point at the datasheet sensitivity.

    The CC2420 datasheet defines its -95 dBm sensitivity as 1 % PER for a
    20-byte PSDU; this gives about 11.5 dB.
    """
    return sensitivity_dbm - sinr_for_success_db(1 - per, psdu) - thermal_noise_dbm(0.0)


def cc2420_prr(snr_db, psdu: int | None = None):
    """TOSSIM's empirical CC2420 curve: (1 - 0.5 erfc(0.9794 (SNR - 2.3851) / sqrt 2))^46.

    Fitted by TOSSIM for its packets; ``psdu`` is accepted for interface
    symmetry and ignored (the exponent 46 is the curve's, not a frame length).
    TOSSIM's code takes ``fabs(SNR - beta2)``, which makes the curve rise
    again below 2.4 dB; we keep it monotonic, which is what the fit meant.
    """
    snr = np.asarray(snr_db, float)
    pse = 0.5 * np.vectorize(math.erfc, otypes=[float])(0.9794 * (snr - 2.3851) / math.sqrt(2))
    return (1.0 - pse) ** 46


def pa_level_dbm(pa_level: int) -> float:
    """CC2420 PA_LEVEL register value to output power; levels between the table's are interpolated."""
    if pa_level in CC2420_PA_LEVEL_DBM:
        return CC2420_PA_LEVEL_DBM[pa_level]
    if not 3 <= pa_level <= 31:
        raise ValueError(f"PA_LEVEL must be between 3 and 31, got {pa_level}")
    levels = sorted(CC2420_PA_LEVEL_DBM)
    return float(np.interp(pa_level, levels, [CC2420_PA_LEVEL_DBM[k] for k in levels]))


def db_to_mw(dbm):
    return 10 ** (np.asarray(dbm, float) / 10)


def mw_to_db(mw):
    return 10 * np.log10(mw)
