"""A faithful stand-in for an e-puck2's Wi-Fi firmware, speaking its documented TCP protocol.

It accepts one host on a loopback port, reads 21-byte command packets
(0x80 first), integrates its wheel step counters from the commanded speeds
(int16, wrapping like the firmware's), and answers each command per its
request bits: header 0x01 + a 38,400-byte RGB565 image, header 0x02 + the
104-byte sensor block (proximity at 37-52, motor steps at 79-82, battery at
83-84, ground sensors from 90), or 0x03 when nothing was requested.
Packets that do not start with 0x80 are ignored, as the firmware does.
"""

from __future__ import annotations

import socket
import struct
import threading
import time


class FakeEpuck2:
    def __init__(self, start_steps: tuple[int, int] = (0, 0)) -> None:
        self.server = socket.create_server(("127.0.0.1", 0))
        self.port = self.server.getsockname()[1]
        self.proximity = [60] * 8
        self.ground = [900, 900, 900]
        self.steps = list(start_steps)
        self.commands: list[tuple[int, int, int]] = []  # (left, right, leds)
        self.ignored = 0
        self.lock = threading.Lock()
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def sensor_block(self) -> bytes:
        block = bytearray(104)
        struct.pack_into("<8H", block, 37, *self.proximity)
        struct.pack_into("<hh", block, 79, *(((s + 32768) % 65536) - 32768 for s in self.steps))
        struct.pack_into("<H", block, 83, 3900)
        struct.pack_into("<3H", block, 90, *self.ground)
        return bytes(block)

    def _serve(self) -> None:
        try:
            conn, _ = self.server.accept()
        except OSError:  # closed before a host connected (a test that refuses the robot first)
            return
        speeds, last = (0, 0), time.monotonic()
        buffer = b""
        with conn:
            while True:
                try:
                    data = conn.recv(4096)
                except OSError:
                    return
                if not data:
                    return
                buffer += data
                while len(buffer) >= 21:
                    packet, buffer = buffer[:21], buffer[21:]
                    now = time.monotonic()
                    with self.lock:
                        for k in range(2):
                            self.steps[k] += round(speeds[k] * (now - last))
                        last = now
                        if packet[0] != 0x80:
                            self.ignored += 1
                            continue
                        left, right = struct.unpack_from("<hh", packet, 3)
                        speeds = (left, right)
                        self.commands.append((left, right, packet[7]))
                        request = packet[1]
                        reply = b""
                        if request & 0x01:
                            reply += b"\x01" + bytes(160 * 120 * 2)
                        if request & 0x02:
                            reply += b"\x02" + self.sensor_block()
                        if not request & 0x03:
                            reply = b"\x03"
                    conn.sendall(reply)

    def close(self) -> None:
        self.server.close()
