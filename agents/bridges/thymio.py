"""The Thymio II through the Thymio Device Manager (TDM), with the ``tdmclient`` package.

The bridge locks the first Thymio the TDM offers, watches its variables, and
every control period sets ``motor.left.target`` / ``motor.right.target`` from
the newest Action and publishes an Observation from ``prox.horizontal`` (7
sensors), ``prox.ground.delta`` (2) and odometry. The Thymio has no wheel
encoders: the bridge integrates the measured ``motor.*.speed`` into virtual
steps (1000 per wheel turn), as the platform spec in ``testbed.platforms``
documents. Motor units: 500 is about 20 cm/s (thymio.org), i.e. 0.4 mm/s a
unit; targets are clipped to +-500.
"""

from __future__ import annotations

import math
import socket
import threading
import time

from agents.api import Observation
from agents.bridges.base import BridgeHub

TDM_PORT = 8596
MOTOR_UNIT_M_S = 0.2 / 500
MAX_TARGET = 500
WHEEL_RADIUS_M = 0.022
STEPS_PER_REV = 1000


def check_reachable(host: str, port: int = TDM_PORT, timeout_s: float = 3.0) -> None:
    """Raise ``OSError`` unless a TDM listens at host:port: checked before the bridge announces itself, so a
    closed port is one error line and not an agent command followed by a traceback."""
    with socket.create_connection((host, port), timeout=timeout_s):
        pass


def wheel_target(rad_s: float) -> int:
    return max(-MAX_TARGET, min(MAX_TARGET, round(rad_s * WHEEL_RADIUS_M / MOTOR_UNIT_M_S)))


def run_thymio_bridge(hub: BridgeHub, host: str = "127.0.0.1", port: int = TDM_PORT, duration_s: float | None = None,
                      stop: threading.Event | None = None) -> int:
    from tdmclient import ClientAsync

    ticks = 0
    steps_per_m = STEPS_PER_REV / (math.tau * WHEEL_RADIUS_M)
    with ClientAsync(tdm_addr=host, tdm_port=port) as client:
        async def prog() -> None:
            nonlocal ticks
            with await client.lock() as node:
                await node.watch(variables=True)
                period = hub.platform.control_period_s
                start = last = time.monotonic()
                steps = [0.0, 0.0]
                while not (stop and stop.is_set()) and (duration_s is None or time.monotonic() - start < duration_s):
                    left, right = (wheel_target(w) for w in hub.current_action().wheels)
                    await node.set_variables({"motor.left.target": [left], "motor.right.target": [right]})
                    await client.sleep(max(start + (ticks + 1) * period - time.monotonic(), 0.0))
                    now = time.monotonic()
                    for k, name in enumerate(("motor.left.speed", "motor.right.speed")):
                        steps[k] += node[name] * MOTOR_UNIT_M_S * steps_per_m * (now - last)
                    last = now
                    hub.publish(Observation(t_s=round(now - start, 6), tick=ticks,
                                            proximity=tuple(float(v) for v in node["prox.horizontal"]),
                                            floor=tuple(float(v) for v in node["prox.ground.delta"]),
                                            wheel_steps=(math.floor(steps[0]), math.floor(steps[1]))))
                    ticks += 1
                await node.set_variables({"motor.left.target": [0], "motor.right.target": [0]})
        client.run_async_program(prog)
    return ticks
