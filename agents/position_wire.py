"""PositionPacket: every robot's position, quantized, in one radio frame.

Seed 002 down-samples the tracker to 1 cm "in order to limit message size"
and sends a single message with all robots rather than fragments. The layout
(little-endian bit packing, pure Python so a robot's controller can decode it):

    byte 0      magic 0xA5
    byte 1      sequence number (mod 256)
    byte 2      robot count N
    byte 3      command: an application byte sent with every fix (the lamp's current target)
    bytes 4..   validity mask, ceil(N / 8) bytes, bit i = robot i was tracked
    then        N x (x bits, y bits), bit-packed, LSB first; x = round((X - x0) / res)

With the defaults (1 cm over the 150 x 90 cm area plus a 10 cm margin on each
side: 8 + 7 bits a robot), 10 robots take 4 + 2 + 19 = 25 bytes, within
TinyOS-2's 28-byte payload. Encoder and decoder must agree on the
``PacketLayout``; the basestation and the agents take it from the scenario's
parameters (seed 002's lamp: ``packet_resolution_m``, ``packet_margin_m``).

It is a wire format robots decode, so it lives with the agents (beside
``box_wire`` and ``deploy_wire``); the tracker's basestation gets the layout
as data and never imports it (``tracker.service.PacketFormat``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache

MAGIC = 0xA5
HEADER_BYTES = 4


@dataclass(frozen=True)
class PacketLayout:
    resolution_m: float = 0.01
    origin_m: tuple[float, float] = (-0.1, -0.1)
    extent_m: tuple[float, float] = (1.7, 1.1)
    """Size of the encodable rectangle from ``origin_m`` (the marked area plus margins)."""

    @classmethod
    def around(cls, area_m: tuple[float, float], resolution_m: float, margin_m: float) -> PacketLayout:
        """The layout covering a marked area of ``area_m`` from (0, 0), plus ``margin_m`` on every side."""
        return cls(resolution_m, (-margin_m, -margin_m), (area_m[0] + 2 * margin_m, area_m[1] + 2 * margin_m))

    @classmethod
    def of(cls, data: dict) -> PacketLayout:
        """From ``as_dict``'s plain data (a scenario hands it to remote agents as JSON); {}: the default."""
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"packet layout: unknown field(s) {', '.join(unknown)}")
        values = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**values)

    def as_dict(self) -> dict:
        return {"resolution_m": self.resolution_m, "origin_m": list(self.origin_m), "extent_m": list(self.extent_m)}

    @cached_property
    def bits(self) -> tuple[int, int]:
        """Bits per coordinate (x, y); kept, as every packet encoded or decoded asks twice."""
        return tuple(max(1, math.ceil(math.log2(e / self.resolution_m + 1))) for e in self.extent_m)

    def size_bytes(self, robots: int) -> int:
        bx, by = self.bits
        return HEADER_BYTES + (robots + 7) // 8 + (robots * (bx + by) + 7) // 8

    def quantize(self, x_m: float, y_m: float) -> tuple[int, int]:
        qx = round((x_m - self.origin_m[0]) / self.resolution_m)
        qy = round((y_m - self.origin_m[1]) / self.resolution_m)
        bx, by = self.bits
        if not (0 <= qx < 2**bx and 0 <= qy < 2**by) or not (
                -1e-9 <= x_m - self.origin_m[0] <= self.extent_m[0] + self.resolution_m / 2
                and -1e-9 <= y_m - self.origin_m[1] <= self.extent_m[1] + self.resolution_m / 2):
            raise ValueError(f"position ({x_m:.3f}, {y_m:.3f}) m is outside the packet's range "
                             f"x {self.origin_m[0]}..{self.origin_m[0] + self.extent_m[0]}, "
                             f"y {self.origin_m[1]}..{self.origin_m[1] + self.extent_m[1]} m")
        return qx, qy

    def encode(self, sequence: int, positions: tuple[tuple[float, float] | None, ...], command: int = 0) -> bytes:
        """One packet in this layout (what the tracker's basestation calls: ``tracker.service.PacketFormat``)."""
        return PositionPacket(sequence, positions, command).encode(self)


DEFAULT_LAYOUT = PacketLayout()


@dataclass(frozen=True)
class PositionPacket:
    sequence: int
    positions: tuple[tuple[float, float] | None, ...]
    """Robot i's (x, y) in metres, or None when the tracker did not see it."""
    command: int = 0

    def encode(self, layout: PacketLayout = DEFAULT_LAYOUT) -> bytes:
        n = len(self.positions)
        if n > 255:
            raise ValueError(f"a PositionPacket holds at most 255 robots, got {n}")
        if not 0 <= self.command <= 255:
            raise ValueError(f"command must be a byte (0-255), got {self.command}")
        bx, by = layout.bits
        mask = 0
        bits, nbits = 0, 0
        for i, p in enumerate(self.positions):
            qx, qy = (0, 0) if p is None else layout.quantize(*p)
            if p is not None:
                mask |= 1 << i
            bits |= (qx | qy << bx) << nbits
            nbits += bx + by
        return (bytes((MAGIC, self.sequence & 0xFF, n, self.command)) + mask.to_bytes((n + 7) // 8, "little")
                + bits.to_bytes((nbits + 7) // 8, "little"))

    @classmethod
    def decode(cls, payload: bytes, layout: PacketLayout = DEFAULT_LAYOUT) -> PositionPacket:
        """Decode; a malformed payload raises ValueError (callers drop and count it). The robots of one process
        that hear a frame decode the same bytes: they share one packet (it is immutable), decoded once
        (``_decode`` remembers the last payloads, never a malformed one; a lamp run's 1,087 decodes were of 157
        payloads)."""
        return cls._decode(bytes(payload), layout)

    @classmethod
    @lru_cache(maxsize=64)
    def _decode(cls, payload: bytes, layout: PacketLayout) -> PositionPacket:
        if len(payload) < HEADER_BYTES or payload[0] != MAGIC:
            raise ValueError("not a PositionPacket")
        sequence, n, command = payload[1], payload[2], payload[3]
        if len(payload) != layout.size_bytes(n):
            raise ValueError(f"PositionPacket for {n} robots must be {layout.size_bytes(n)} bytes, "
                             f"got {len(payload)}")
        mask_bytes = (n + 7) // 8
        mask = int.from_bytes(payload[HEADER_BYTES:HEADER_BYTES + mask_bytes], "little")
        bits = int.from_bytes(payload[HEADER_BYTES + mask_bytes:], "little")
        bx, by = layout.bits
        x_mask, y_mask, stride = 2**bx - 1, 2**by - 1, bx + by
        (x0, y0), resolution = layout.origin_m, layout.resolution_m
        positions: list[tuple[float, float] | None] = []
        for i in range(n):
            if mask >> i & 1:
                word = bits >> (i * stride)
                positions.append((round(x0 + (word & x_mask) * resolution, 9),
                                  round(y0 + ((word >> bx) & y_mask) * resolution, 9)))
            else:
                positions.append(None)
        return cls(sequence, tuple(positions), command)
