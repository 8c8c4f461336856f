"""Radio parameters, each with where its default comes from. A plain dataclass: scenario
specs validate it (pydantic accepts dataclasses) and ``testbed radio fit`` writes a TOML
file of the channel fields that a scenario loads over these defaults."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Literal

from radio.phy import MAX_PAYLOAD_BYTES, noise_figure_for_sensitivity_db

CC2420_NOISE_FIGURE_DB = round(noise_figure_for_sensitivity_db(), 2)  # 11.54 dB: see radio/README.md


@dataclass(frozen=True)
class RadioConfig:
    # --- channel ---------------------------------------------------------------
    path_loss_exponent: float = 3.0
    """Log-distance exponent (ns-3 and TOSSIM default 3; Castalia 2.4)."""
    reference_loss_db: float = 46.68
    """Loss at the reference distance (ns-3 LogDistancePropagationLossModel: Friis at 1 m, 2.4 GHz)."""
    reference_distance_m: float = 1.0
    """Where ``reference_loss_db`` holds."""
    shadowing_sigma_db: float = 4.0
    """Static log-normal shadowing per link (Castalia 4 dB; TOSSIM 3 dB)."""
    shadowing_symmetric: bool = True
    """One shadowing draw for both directions of a link (false: one each way)."""
    fading_sigma_db: float = 0.0
    """Optional temporal fading: an independent Gaussian (dB) per frame and link."""
    board_sigma_db: float = 0.0
    """Optional per-board offset of transmit power and receiver gain (manufacturing spread)."""
    noise_figure_db: float = CC2420_NOISE_FIGURE_DB
    """Puts the annex-E curve's 1 % PER point (20-byte PSDU) at the CC2420's -95 dBm sensitivity."""
    error_model: Literal["oqpsk", "cc2420"] = "oqpsk"
    """``oqpsk``: IEEE 802.15.4 annex E per bit; ``cc2420``: TOSSIM's empirical curve per frame."""
    sync_threshold_db: float = -5.0
    """A receiver locks onto a frame only if its SINR at the start exceeds this (ns-3 lr-wpan)."""
    cca_threshold_dbm: float = -77.0
    """Energy-detection CCA threshold (TinyOS-1 CC2420 setting; TOSSIM uses -72)."""
    cutoff_dbm: float = -110.0
    """Signals weaker than this at a node are ignored altogether: neither received nor
    counted as interference (about 15 dB under the noise floor)."""
    capture: bool = False
    """If true, a frame stronger by ``capture_threshold_db`` than the one being received takes over."""
    capture_threshold_db: float = 3.0
    """How much stronger a frame must be to capture the receiver (with ``capture``)."""
    # --- node --------------------------------------------------------------------
    tx_power_dbm: float = 0.0
    """Transmit power (0 dBm: the CC2420 at PA_LEVEL 31; see ``radio.phy.pa_level_dbm``)."""
    tx_gain_db: float = 0.0
    """Antenna and board gain on transmit (dBi; negative is a loss: a detuned antenna, a lossy layout)."""
    rx_gain_db: float = 0.0
    """Antenna and board gain on receive, applied to every signal the node hears (wanted, interfering
    and what CCA measures), not to its thermal noise: a loss before the receiver."""
    antenna_height_m: float = 0.05
    """Height of the antenna above the floor (distances are 3-D)."""
    # --- MAC ---------------------------------------------------------------------
    mac: Literal["csma", "tinyos2"] = "tinyos2"
    """``csma``: unslotted 802.15.4 CSMA-CA; ``tinyos2``: the TinyOS-2 CC2420 backoff the boards ran."""
    payload_limit_bytes: int = 28
    """TinyOS-2 TOSH_DATA_LENGTH."""
    queue_limit: int = 8
    """Frames a node's MAC queues; one more is a ``host_drop``."""
    unicast_retries: int = 3
    """macMaxFrameRetries."""
    min_be: int = 3
    """macMinBE, the first CSMA backoff exponent (``csma``)."""
    max_be: int = 5
    """macMaxBE (``csma``)."""
    max_csma_backoffs: int = 4
    """macMaxCSMABackoffs: busy channel assessments before a ``channel_access_failure`` (``csma``)."""
    max_congestion_backoffs: int = 1000
    """TinyOS-2 retries congestion backoff without limit; a bound keeps a jammed run finite."""
    # --- host --------------------------------------------------------------------
    tx_host_drop_prob: float = 0.0
    """Loss between the host and its radio before transmission (serial link, buffers)."""
    rx_host_drop_prob: float = 0.0
    """Loss between the radio and its host after a successful reception."""

    def __post_init__(self) -> None:
        for name in ("tx_host_drop_prob", "rx_host_drop_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be between 0 and 1")
        if not 0 < self.payload_limit_bytes <= MAX_PAYLOAD_BYTES:
            raise ValueError(f"payload_limit_bytes must be between 1 and {MAX_PAYLOAD_BYTES}")
        for name in ("shadowing_sigma_db", "fading_sigma_db", "board_sigma_db"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must not be negative")
        if self.path_loss_exponent <= 0 or self.reference_distance_m <= 0:
            raise ValueError("path_loss_exponent and reference_distance_m must be positive")

    def with_file(self, path: str | Path | None) -> RadioConfig:
        """These settings overridden by a parameter file (e.g. from ``testbed radio fit``, or a profile)."""
        if not path:
            return self
        return replace(self, **read_radio_file(path))

    def node_part(self) -> dict[str, object]:
        """The fields that belong to one node (its radio, antenna and host), not to the room."""
        return {name: getattr(self, name) for name in NODE_FIELDS}


NODE_FIELDS = ("tx_power_dbm", "tx_gain_db", "rx_gain_db", "antenna_height_m", "mac", "payload_limit_bytes",
               "queue_limit", "unicast_retries", "min_be", "max_be", "max_csma_backoffs", "max_congestion_backoffs",
               "tx_host_drop_prob", "rx_host_drop_prob")
"""Per-node settings: each node of a network may have its own (``RadioNetwork.add_node``). The other fields
describe the channel (the room) or the model, and the network's configuration holds them for every node."""


def read_radio_file(path: str | Path) -> dict[str, object]:
    """A radio parameter file's values: flat, under ``[radio]`` (``testbed radio fit``), or a profile's
    ``[channel]`` and ``[node]`` tables (``radio/profiles/``). Unknown names are an error."""
    data = tomllib.loads(Path(path).read_text())
    if "radio" in data:
        data = data["radio"]
    values: dict[str, object] = {}
    for key, value in data.items():
        if key in ("channel", "node") and isinstance(value, dict):
            values.update(value)
        elif isinstance(value, dict) and key != "calibration":  # [calibration]: how a profile was made
            raise ValueError(f"{path}: unknown table [{key}]; a radio file has [channel], [node], [calibration]")
        elif not isinstance(value, dict):
            values[key] = value
    known = {f.name for f in fields(RadioConfig)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ValueError(f"{path}: unknown radio parameter(s) {', '.join(unknown)}")
    return values
