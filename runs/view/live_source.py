"""A live run's newest state, from its zenoh keys: a viewer is one more client of ``docs/protocol.md``.

It subscribes to ``tb/S/world`` (the emulator's world states), ``tb/S/tracker``
(fixes), ``tb/S/events`` (the run's end) and ``tb/S/robot/*/obs`` (each
robot's last observation, for the page's details), and asks ``tb/S/scene``
once. It keeps only the newest of each: a slow page is sent the newest state
when it asks, never a queue. Malformed messages are dropped and counted.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

from agents.runtime import zenoh_config
from agents.wire import WireError, decode_message, decode_world


class LiveSource:
    def __init__(self, session: str, connect: str, timeout_s: float = 30.0) -> None:
        import zenoh

        self.prefix = f"tb/{session}"
        self.z = zenoh.open(zenoh_config(connect=connect))
        self.lock = threading.Condition()
        self.version = 0
        """Counts the states taken (the page asks for one newer than the last it had)."""
        self.state: dict[str, Any] | None = None
        self.fixes: list[list[float]] = []
        self.observations: dict[int, dict[str, Any]] = {}
        self.ended: dict[str, Any] | None = None
        self.dropped = 0
        self._subscribers = [
            self.z.declare_subscriber(f"{self.prefix}/world", self._on_world),
            self.z.declare_subscriber(f"{self.prefix}/tracker", self._on_tracker),
            self.z.declare_subscriber(f"{self.prefix}/events", self._on_event),
            self.z.declare_subscriber(f"{self.prefix}/robot/*/obs", self._on_observation),
        ]
        self.scene = self._ask_scene(timeout_s)

    def current_scene(self) -> dict[str, Any]:
        """The scene, asked again if a world state says it changed (a scenario built its arena only when
        the run began)."""
        with self.lock:
            newer = (self.state or {}).get("scene", 0) > self.scene.get("version", 0)
        if newer:
            with contextlib.suppress(TimeoutError):
                self.scene = self._ask_scene(5.0, close_on_timeout=False)
        return self.scene

    def _ask_scene(self, timeout_s: float, close_on_timeout: bool = True) -> dict[str, Any]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for reply in self.z.get(f"{self.prefix}/scene", timeout=2.0):
                if reply.ok is not None:
                    with contextlib.suppress(WireError):
                        scene = decode_world(bytes(reply.ok.payload.to_bytes()))
                        scene.pop("v", None)
                        return scene
            time.sleep(0.2)
        if close_on_timeout:
            self.close()
        raise TimeoutError(f"no emulator answered on {self.prefix}/scene within {timeout_s:g} s")

    def _decode(self, sample: Any, kind: str) -> dict[str, Any] | None:
        try:
            data = bytes(sample.payload.to_bytes())
            return decode_world(data) if kind == "world" else decode_message(data, kind)
        except WireError:
            with self.lock:
                self.dropped += 1
            return None

    def _on_world(self, sample: Any) -> None:
        state = self._decode(sample, "world")
        if state is None or not isinstance(state.get("robots"), list):
            return
        state.pop("v", None)
        with self.lock:
            state["fixes"] = self.fixes
            self.state, self.version = state, self.version + 1
            self.lock.notify_all()

    def _on_tracker(self, sample: Any) -> None:
        frame = self._decode(sample, "tracker")
        if frame is None:
            return
        with self.lock:
            self.fixes = [[t.get("id"), t.get("x_m"), t.get("y_m")] for t in frame.get("tracks", [])
                          if isinstance(t, dict)]

    def _on_event(self, sample: Any) -> None:
        event = self._decode(sample, "event")
        if event is not None and event.get("event") == "run_end":
            with self.lock:
                self.ended = {"status": event.get("status"), "t_s": event.get("t_s")}
                self.lock.notify_all()

    def _on_observation(self, sample: Any) -> None:
        obs = self._decode(sample, "observation")
        if obs is None:
            return
        robot = str(sample.key_expr).split("/")[-2]
        if robot.isdigit():
            with self.lock:
                self.observations[int(robot)] = obs

    def newer_than(self, version: int, timeout_s: float) -> tuple[int, dict[str, Any] | None, dict | None]:
        """(version, state, end): the newest state once it is newer than ``version``, or the run's end, or
        what there is after ``timeout_s``."""
        with self.lock:
            self.lock.wait_for(lambda: self.version > version or self.ended is not None, timeout=timeout_s)
            return self.version, self.state, self.ended

    def robot_details(self, robot: int) -> dict[str, Any]:
        with self.lock:
            obs = self.observations.get(robot)
            pose = next((r for r in (self.state or {}).get("robots", []) if r and r[0] == robot), None)
        details: dict[str, Any] = {"robot": robot}
        if pose is not None:
            details.update(x_m=round(pose[1], 4), y_m=round(pose[2], 4), heading_rad=round(pose[3], 3))
        if obs is not None:
            details["last_observation"] = {k: obs[k] for k in ("t_s", "tick", "proximity", "floor", "wheel_steps")
                                           if k in obs}
            details["frames_in_last_observation"] = len(obs.get("rx", []))
        return details

    def close(self) -> None:
        for subscriber in self._subscribers:
            subscriber.undeclare()
        self.z.close()
