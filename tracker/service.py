"""The tracker as a running service, and the basestation that broadcasts its positions.

``TrackerService`` captures a frame at the camera's rate and makes it
available ``latency_s`` later (outage windows capture nothing). A capture may
hand back, instead of the frame, a call that makes it
(``AnalyticTracker.capture``: its draws taken at the capture): the frame is
then made when it is first read (``latest``) or handed to a listener, so a
frame nobody reads costs only its draws.
``PositionBroadcaster`` is seed 002's basestation job: about once a second
(with jitter) it takes the latest available frame, quantizes it into one
packet (the robots' format, handed in: ``PacketFormat``) and hands it to the radio. Both are plain SimPy processes
that know nothing of the simulator: they get a ``capture(t)`` and a
``send(payload)`` callable.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from typing import Protocol

import numpy as np
import simpy

from tracker.frames import TrackerFrame

Captured = TrackerFrame | Callable[[], TrackerFrame]
"""What a capture hands back: the frame, or a call that makes it."""


class TrackerService:
    def __init__(self, env: simpy.Environment, capture: Callable[[float], Captured], rate_hz: float,
                 latency_s: float, outages: tuple[tuple[float, float], ...] = ()) -> None:
        self.env, self.capture, self.rate_hz, self.latency_s = env, capture, rate_hz, latency_s
        self.outages = outages
        self._latest: Captured | None = None
        self._latest_t_s = -math.inf
        self.listeners: list[Callable[[TrackerFrame], None]] = []
        self.captured = 0
        env.process(self._run())

    @property
    def latest(self) -> TrackerFrame | None:
        """The newest frame available (by capture time), made now if it was not yet."""
        if callable(self._latest):
            self._latest = self._latest()
        return self._latest

    def in_outage(self, t_s: float) -> bool:
        return any(start <= t_s < end for start, end in self.outages)

    def _run(self) -> Iterator[simpy.Event]:
        k = 0
        while True:
            if not self.in_outage(self.env.now):
                frame = self.capture(self.env.now)
                self.captured += 1
                if self.latency_s > 0:
                    self.env.process(self._deliver(frame, self.env.now))
                else:
                    self._publish(frame, self.env.now)
            k += 1
            yield self.env.timeout(k / self.rate_hz - self.env.now)

    def _deliver(self, frame: Captured, t_s: float) -> Iterator[simpy.Event]:
        yield self.env.timeout(self.latency_s)
        self._publish(frame, t_s)

    def _publish(self, frame: Captured, t_s: float) -> None:
        """``frame``, captured at ``t_s`` (its ``t_s``), is available now."""
        if self.listeners and callable(frame):
            frame = frame()
        if t_s >= self._latest_t_s:
            self._latest, self._latest_t_s = frame, t_s
        for listener in self.listeners:
            listener(frame)


class PacketFormat(Protocol):
    """How positions go into a radio packet: the robots' wire format (``agents.position_wire.PacketLayout``),
    handed in by whoever wires the basestation, so the tracker never imports agent code."""

    def quantize(self, x_m: float, y_m: float) -> tuple[int, int]:
        """The position's cells; ValueError outside the encodable area."""
        ...

    def encode(self, sequence: int, positions: tuple[tuple[float, float] | None, ...], command: int) -> bytes: ...


class PositionBroadcaster:
    def __init__(self, env: simpy.Environment, service: TrackerService, send: Callable[[bytes], bool], robots: int,
                 rng: np.random.Generator, layout: PacketFormat, period_s: float = 1.0,
                 jitter_s: float = 0.05, start_s: float = 0.0, max_age_s: float = 1.0) -> None:
        """``send(payload)`` returns False when the basestation is off. Frames older than ``max_age_s``
        (a tracker outage) are not re-sent. ``layout``: the packet format, as the robots decode it."""
        self.env, self.service, self.send, self.robots, self.rng = env, service, send, robots, rng
        self.layout, self.period_s, self.jitter_s, self.max_age_s = layout, period_s, jitter_s, max_age_s
        self.sequence = 0
        self.sent = 0
        self.skipped = 0
        self.out_of_range = 0
        self.send_times: list[float] = []
        self.capture_times: list[float] = []
        """Capture time of the frame in each packet sent (packet ``sequence`` k is entry k mod 256)."""
        self._last_frame = -1
        self.command = 0
        """Sent in every packet's command byte (the lamp's current target)."""
        env.process(self._run(start_s))

    def packet(self, frame: TrackerFrame) -> bytes:
        positions = []
        for p in frame.positions(self.robots):
            if p is not None:
                try:
                    self.layout.quantize(*p)
                except ValueError:
                    self.out_of_range += 1
                    p = None
            positions.append(p)
        return self.layout.encode(self.sequence, tuple(positions), self.command)

    def _run(self, start_s: float) -> Iterator[simpy.Event]:
        yield self.env.timeout(start_s)
        k = 0
        while True:
            k += 1
            target = start_s + k * self.period_s + float(self.rng.uniform(-self.jitter_s, self.jitter_s))
            yield self.env.timeout(max(target - self.env.now, 0.0))
            frame = self.service.latest
            if frame is None or frame.frame_number == self._last_frame or self.env.now - frame.t_s > self.max_age_s:
                self.skipped += 1
                continue
            if self.send(self.packet(frame)):
                self._last_frame = frame.frame_number
                self.sequence += 1
                self.sent += 1
                self.send_times.append(self.env.now)
                self.capture_times.append(frame.t_s)
