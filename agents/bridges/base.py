"""The zenoh side of a bridge: one robot, presented exactly as the emulator presents it.

The bridge declares ``tb/S/emulator``, answers ``tb/S/info`` with the robot's
controller, platform and a fresh random seed, accepts the first agent that
declares a token for the robot (``agent_accepted`` on ``tb/S/events``), publishes an Observation on
``tb/S/robot/<id>/obs`` every control period from the robot's own sensors, and
applies the newest Action from ``tb/S/robot/<id>/act`` (real time: the robot
does not wait). Radio frames in ``Action.tx`` have nowhere to go on a robot
without the radio turret and are counted, not sent.
"""

from __future__ import annotations

import secrets
import threading
import time
from collections import Counter
from typing import Any

from agents.api import STOP, Action, Observation, PlatformSpec
from agents.runtime import zenoh_config
from agents.wire import WireError, decode_action, encode_info, encode_observation, platform_to_dict


class BridgeHub:
    def __init__(self, robot_id: int, controller: str, kwargs: dict[str, Any], platform: PlatformSpec,
                 listen: str, session_id: str | None = None, **auth: Any) -> None:
        import zenoh

        self._delete = zenoh.SampleKind.DELETE  # a liveliness token gone (compared by value)
        self.robot_id, self.controller, self.kwargs, self.platform = robot_id, controller, kwargs, platform
        self.session_id = session_id or secrets.token_hex(8)
        self.prefix = f"tb/{self.session_id}"
        self.counters: Counter[str] = Counter()
        self.lock = threading.Lock()
        self.action: Action = STOP
        self.latest_tick = -1
        self.seed = {"entropy": secrets.randbits(63), "spawn_key": []}
        self.z = zenoh.open(zenoh_config(listen=listen, **auth))
        self.token = self.z.liveliness().declare_token(f"{self.prefix}/emulator")
        self.queryable = self.z.declare_queryable(f"{self.prefix}/info", self._on_query)
        self.obs = self.z.declare_publisher(f"{self.prefix}/robot/{robot_id}/obs")
        self.acts = self.z.declare_subscriber(f"{self.prefix}/robot/{robot_id}/act", self._on_action)
        self.agent: str | None = None
        """The accepted agent's instance: one agent per robot, as the emulator takes them."""
        self.events = self.z.declare_publisher(f"{self.prefix}/events")
        self.tokens = self.z.liveliness().declare_subscriber(f"{self.prefix}/agent/*/*", self._on_token, history=True)

    def agent_command(self, connect: str, program: str = "testbed") -> str:
        """The command that starts this robot's agent; ``program`` the path of the ``testbed`` script."""
        return (f"{program} agent {self.controller} --robot {self.robot_id} --session {self.session_id} "
                f"--connect {connect}")

    def _on_query(self, query: Any) -> None:
        info = {"session": self.session_id, "robots": {str(self.robot_id): {
            "controller": self.controller, "kwargs": self.kwargs, "platform": platform_to_dict(self.platform),
            "control_period_s": self.platform.control_period_s, "params": {}, "rng_seed": self.seed,
            "radio_payload_limit_bytes": None, "state": "running" if self.agent else "waiting"}}}
        query.reply(f"{self.prefix}/info", encode_info(info))

    def _on_token(self, sample: Any) -> None:
        *_, robot, instance = str(sample.key_expr).split("/")
        if robot != str(self.robot_id) or sample.kind == self._delete:
            return
        with self.lock:
            if self.agent is None:
                self.agent = instance
                event = {"event": "agent_accepted", "robot": self.robot_id, "instance": instance}
            elif instance != self.agent:
                self.counters["refused_duplicate"] += 1
                event = {"event": "agent_refused", "robot": self.robot_id, "instance": instance,
                         "reason": "duplicate"}
            else:
                return
        self.events.put(encode_info(event))

    def _on_action(self, sample: Any) -> None:
        try:
            robot, tick, action = decode_action(bytes(sample.payload.to_bytes()))
        except WireError:
            with self.lock:
                self.counters["dropped_malformed"] += 1
            return
        with self.lock:
            if robot != self.robot_id or tick < self.latest_tick:
                self.counters["dropped_stale"] += 1
                return
            self.latest_tick, self.action = tick, action
            self.counters["actions"] += 1
            self.counters["tx_frames_not_sent"] += len(action.tx)

    def publish(self, obs: Observation) -> None:
        self.obs.put(encode_observation(self.robot_id, obs))

    def current_action(self) -> Action:
        with self.lock:
            return self.action

    def close(self) -> None:
        self.token.undeclare()
        self.z.close()


def run_bridge(hub: BridgeHub, read: Any, write: Any, duration_s: float | None = None,
               stop: threading.Event | None = None) -> int:
    """Every control period: write the newest action to the robot, read its sensors, publish them.

    ``read()`` returns (proximity, floor, wheel_steps); ``write(action)`` sends the wheel speeds.
    Returns the number of ticks.
    """
    period = hub.platform.control_period_s
    start = time.monotonic()
    tick = 0
    while not (stop and stop.is_set()) and (duration_s is None or time.monotonic() - start < duration_s):
        write(hub.current_action())
        proximity, floor, steps = read()
        hub.publish(Observation(t_s=round(time.monotonic() - start, 6), tick=tick, proximity=tuple(proximity),
                                floor=tuple(floor), wheel_steps=steps))
        tick += 1
        time.sleep(max(start + tick * period - time.monotonic(), 0.0))
    write(STOP)
    read()  # the command goes out with the next exchange: make sure the robot gets the stop
    return tick
