"""The radio range test of seed 002 Sec. IV-B: one transmitter, receivers in a line.

The transmitter broadcasts ``packets`` frames at ``rate_hz``; each of the
``receivers`` nodes, at known distances along a line, counts what it
receives. Seed 002 runs 250 packets at 2 packets/s, three power settings, 16
runs each, and regresses reception against distance; it does not give the
distances or power levels. The defaults here (PA_LEVEL 3, 5 and 7, receivers
every 1.25 m out to 20 m) are our choice, so that the 50 % points of the
default channel fall inside the line; set them to match your own test.

Nothing moves, so this scenario runs the radio alone, without the physics.
A run's seed depends on its replicate only, so replicate r has the same
shadowing at every power, as the real test's robots stood in the same places
at each setting; ``link`` in robots.csv (replicate:receiver) names that
physical link for ``testbed radio fit``.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import ClassVar

import numpy as np
import simpy
from pydantic import Field, model_validator

from radio import phy
from radio.config import RadioConfig
from radio.mac import BROADCAST
from radio.network import MESSAGE_COLUMNS, RadioNetwork
from runs.scenarios.base import RunResult, check_profiles, radio_over_profile
from runs.spec import RunSpec, SpecError, Strict
from testbed.arena import Arena
from testbed.rng import Streams

TRANSMITTER = 0


class RangeTestParams(Strict):
    pa_level: int = Field(7, ge=3, le=31)
    """CC2420 PA_LEVEL of the transmitter (3: -25 dBm ... 31: 0 dBm)."""
    packets: int = Field(250, ge=1)
    """Broadcasts the transmitter sends (seed 002: 250)."""
    rate_hz: float = Field(2.0, gt=0)
    """Broadcasts per second (seed 002: 2)."""
    receivers: int = Field(16, ge=1)
    """Receivers on the line."""
    first_m: float = Field(1.25, gt=0)
    """Distance of the first receiver from the transmitter."""
    spacing_m: float = Field(1.25, gt=0)
    """Distance between neighbouring receivers."""
    distances_m: list[float] | None = None
    """Explicit receiver distances; overrides ``receivers``, ``first_m`` and ``spacing_m``."""
    payload_bytes: int = Field(20, ge=0)
    """MAC payload of each broadcast."""
    height_m: float = Field(0.05, ge=0)
    """Antenna height of every node above the floor."""
    radio_profile: str = "generic"
    """Every node's radio profile (``radio/profiles/``, or a .toml path): ``epuck_board`` for seed 002's
    boards (``runs/experiments/range_test_epuck.toml``)."""
    radio: RadioConfig = RadioConfig()
    """``radio_profile``'s values with whatever ``[params.radio]`` sets over them; ``tx_power_dbm`` is
    ``pa_level``'s."""
    radio_file: str | None = None
    """A parameter file (e.g. from ``testbed radio fit``) laid over the profile; ``[params.radio]`` over it."""

    @model_validator(mode="before")
    @classmethod
    def _radio_from_profile(cls, data):
        """The transmitter's power is ``pa_level``'s, written into ``radio.tx_power_dbm`` so that one column
        says what was sent (the receivers never transmit)."""
        if isinstance(data, dict) and isinstance(data.get("radio"), dict) and "tx_power_dbm" in data["radio"]:
            raise ValueError("radio.tx_power_dbm: the transmitter's power is set by pa_level")
        data = radio_over_profile(data, cls.model_fields["radio_profile"].default)
        if not isinstance(data, dict):
            return data
        level, radio = data.get("pa_level", cls.model_fields["pa_level"].default), data.get("radio")
        if isinstance(level, int) and not isinstance(level, bool) and 3 <= level <= 31:  # else: pydantic says
            if isinstance(radio, dict):
                data = {**data, "radio": {**radio, "tx_power_dbm": phy.pa_level_dbm(level)}}
            elif isinstance(radio, RadioConfig):
                data = {**data, "radio": replace(radio, tx_power_dbm=phy.pa_level_dbm(level))}
        return data


def distances_m(p: RangeTestParams) -> np.ndarray:
    if p.distances_m is not None:
        return np.asarray(p.distances_m, float)
    return p.first_m + p.spacing_m * np.arange(p.receivers)


def d50_m(distances: np.ndarray, prr: np.ndarray) -> float:
    """Where the reception ratio first falls through 0.5 (linear interpolation); NaN if it never does."""
    for k in range(1, len(prr)):
        if prr[k - 1] >= 0.5 > prr[k]:
            d0, d1, p0, p1 = distances[k - 1], distances[k], prr[k - 1], prr[k]
            return float(d0 + (p0 - 0.5) / (p0 - p1) * (d1 - d0))
    return math.nan


class RangeTestScenario:
    name = "range_test"
    Params = RangeTestParams
    metrics: ClassVar[dict[str, str]] = {
        "sent": "Broadcasts the transmitter sent",
        "mean_prr": "Packet reception ratio, mean over the receivers",
        "d50_m": "Where the reception ratio first falls through 0.5 along the line (linear interpolation; empty "
                 "if it never does)",
        "on_air": "Broadcasts that went on the air (the rest failed channel access)"}
    robot_columns: ClassVar[dict[str, str]] = {
        "robot": "The receiver's node id (1, 2, ...; the transmitter is 0)",
        "distance_to_transmitter_m": "The receiver's distance from the transmitter",
        "pa_level": "The transmitter's CC2420 PA_LEVEL",
        "tx_power_dbm": "The transmitter's output power",
        "sent": "Broadcasts sent",
        "received": "Broadcasts this receiver received",
        "prr": "received / sent",
        "link": "replicate:receiver, the physical link (the same at every power of a replicate), for "
                "`testbed radio fit`"}

    def arena(self, params: RangeTestParams) -> Arena:
        return Arena(area_m=(float(distances_m(params).max()) + 1.0, 1.0), lines=False)

    def config(self, p: RangeTestParams) -> RadioConfig:
        try:
            p.radio.with_file(p.radio_file)  # a bad file: one line here; its values are in p.radio already
            return p.radio
        except (OSError, ValueError) as e:
            raise SpecError("params.radio_file", str(e)) from None

    def check(self, p: RangeTestParams) -> None:
        check_profiles(("params.radio_profile", p.radio_profile))
        if p.distances_m is not None and (not p.distances_m or min(p.distances_m) <= 0):
            raise SpecError("params.distances_m", "needs at least one distance, all positive")
        if p.payload_bytes > p.radio.payload_limit_bytes:
            raise SpecError("params.payload_bytes", f"must not exceed radio.payload_limit_bytes "
                            f"({p.radio.payload_limit_bytes})")
        self.config(p)

    def run(self, run: RunSpec) -> RunResult:
        p: RangeTestParams = run.params
        streams = Streams(run.seed)
        env = simpy.Environment()
        config = self.config(p)
        net = RadioNetwork(env, config, streams.get, record=run.record.messages)
        power = config.tx_power_dbm
        net.add_node(TRANSMITTER, (0.0, 0.0, p.height_m), config)
        distances = distances_m(p)
        for k, d in enumerate(distances):
            net.add_node(k + 1, (float(d), 0.0, p.height_m))
        count = len(distances)

        def transmitter():
            for _ in range(p.packets):
                net.send(TRANSMITTER, bytes(p.payload_bytes), BROADCAST)
                yield env.timeout(1.0 / p.rate_hz)
        env.process(transmitter())
        env.run(until=min(run.duration_s, p.packets / p.rate_hz + 1.0))  # duration_s caps the test
        sent = net.counters[TRANSMITTER].sent
        received = np.array([net.counters[k + 1].received for k in range(count)])
        prr = received / max(sent, 1)
        robots = [{"robot": k + 1, "distance_to_transmitter_m": float(d), "pa_level": p.pa_level, "tx_power_dbm": power,
                   "sent": sent, "received": int(r), "prr": float(q), "link": f"{run.replicate}:{k + 1}"}
                  for k, (d, r, q) in enumerate(zip(distances, received, prr, strict=True))]
        metrics = {"sent": sent, "mean_prr": float(prr.mean()),
                   "d50_m": d50_m(distances, prr),
                   "on_air": net.macs[TRANSMITTER].transmitted}
        return RunResult(status="ok", metrics=metrics, robots=robots, sim_time_s=float(env.now),
                         messages=net.messages if run.record.messages else None, message_columns=MESSAGE_COLUMNS)


RANGE_TEST = RangeTestScenario()
