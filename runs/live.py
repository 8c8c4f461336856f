"""Live mode: the scenario's agents run as separate processes and talk to the emulator over zenoh.

The kernel calls ``agent.step(obs)`` at each control tick. In live mode each
agent is a ``RemoteAgent`` proxy: ``step`` publishes the Observation on
``tb/S/robot/<id>/obs`` and, in lockstep, waits for the Action tagged with
that tick on ``tb/S/robot/<id>/act``; after ``deadline_s`` of wall time it
reuses the previous action and counts the tick late. Because the simulation
waits for every action, a lockstep run gives the same rows and trajectories
as the in-process run with the same seed.

In realtime mode (hardware in the loop) simulated time is paced to the wall
clock times ``factor``; observations go out without waiting and each robot
applies the newest action that has arrived (``overruns`` counts ticks the
simulation could not keep up with, ``no_new_action`` ticks without a fresh
action). Realtime runs are not reproducible to the byte.

A robot whose agent's liveliness token disappears is stopped (wheels 0, for
good), the run's status becomes ``agent_lost``, and the run goes on. Every
malformed or unexpected message (undecodable, unknown robot, stale tick,
oversize) is dropped and counted; counts and events go to
``live_events.json`` beside the results, never into the tables (which stay
comparable with in-process runs). Tracker frames go out on ``tb/S/tracker``
and, with ``swistrack_port``, to SwisTrack clients over TCP (loopback);
events (a lost agent) on ``tb/S/events``.
"""

from __future__ import annotations

import contextlib
import secrets
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.api import STOP, Action, AgentInfo, Observation
from agents.runtime import zenoh_config
from agents.wire import MAX_MESSAGE_BYTES, WireError, decode_action, encode_info, encode_observation, platform_to_dict


@dataclass
class RobotLink:
    controller: str
    kwargs: dict[str, Any]
    info: AgentInfo | None = None
    waiting_tick: int | None = None
    action: Action | None = None
    last: Action = STOP
    arrived: threading.Event = field(default_factory=threading.Event)
    present: bool = False
    lost: bool = False
    latest_tick: int = -1


class LiveHub:
    """The emulator's zenoh side: publishers, the action subscriber, liveliness, the info queryable."""

    def __init__(self, listen: str, session_id: str | None = None, deadline_s: float = 2.0,
                 startup_timeout_s: float = 60.0, user: str | None = None, password: str | None = None,
                 config_file: str | None = None, mode: str = "lockstep", factor: float = 1.0) -> None:
        import zenoh

        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {mode!r}")
        self.mode, self.factor = mode, factor
        self.wall_start = 0.0
        self.startup_timeout_s = startup_timeout_s
        self._dictionary = None
        if user is not None:  # the listener checks connecting peers against a user:password file
            self._dictionary = tempfile.NamedTemporaryFile("w", suffix=".txt", prefix="zenoh_users_")  # noqa: SIM115
            self._dictionary.write(f"{user}:{password or ''}\n")
            self._dictionary.flush()
        self.on_ready: Any = None
        """Called once with the robots' links when the scenario has built its agents (spawns them)."""
        self.started = False
        self.session_id = session_id or secrets.token_hex(8)
        self.prefix = f"tb/{self.session_id}"
        self.listen, self.deadline_s = listen, deadline_s
        self.links: dict[int, RobotLink] = {}
        self.counters: Counter[str] = Counter()
        self.events: list[dict[str, Any]] = []
        self.lock = threading.Lock()
        self.z = zenoh.open(zenoh_config(listen=listen, user=user, password=password, config_file=config_file,
                                         dictionary_file=self._dictionary.name if self._dictionary else None))
        self.token = self.z.liveliness().declare_token(f"{self.prefix}/emulator")
        self.clock = self.z.declare_publisher(f"{self.prefix}/clock")
        self.tracker = self.z.declare_publisher(f"{self.prefix}/tracker")
        self.event_pub = self.z.declare_publisher(f"{self.prefix}/events")
        self.publishers: dict[int, Any] = {}
        self.queryable = self.z.declare_queryable(f"{self.prefix}/info", self._on_query)
        self.actions = self.z.declare_subscriber(f"{self.prefix}/robot/*/act", self._on_action)
        self.liveliness = self.z.liveliness().declare_subscriber(f"{self.prefix}/agent/*", self._on_liveliness,
                                                                 history=True)

    # --- proxies -------------------------------------------------------------------
    def factory(self, controller: str, **kwargs: Any) -> RemoteAgent:
        return RemoteAgent(self, controller, kwargs)

    def register(self, robot_id: int, link: RobotLink) -> None:
        with self.lock:
            existing = self.links.get(robot_id)
            if existing is not None:  # a token seen before the scenario built its agents
                link.present = existing.present
            self.links[robot_id] = link
        self.publishers[robot_id] = self.z.declare_publisher(f"{self.prefix}/robot/{robot_id}/obs")

    def info(self) -> dict[str, Any]:
        robots = {}
        for robot_id, link in sorted(self.links.items()):
            if link.info is None:
                continue
            robots[str(robot_id)] = {"controller": link.controller, "kwargs": link.kwargs,
                                     "platform": platform_to_dict(link.info.platform),
                                     "control_period_s": link.info.control_period_s, "params": link.info.params,
                                     "rng_seed": link.info.rng_seed}
        return {"session": self.session_id, "robots": robots}

    def wait_for_agents(self, timeout_s: float) -> list[int]:
        """Wait until every robot's agent has declared its token; return the missing ones."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                missing = [r for r, link in self.links.items() if not link.present]
            if not missing:
                return []
            time.sleep(0.05)
        return missing

    # --- zenoh callbacks ---------------------------------------------------------------
    def _on_query(self, query: Any) -> None:
        query.reply(f"{self.prefix}/info", encode_info(self.info()))

    def _drop(self, reason: str) -> None:
        with self.lock:
            self.counters[f"dropped_{reason}"] += 1

    def _on_action(self, sample: Any) -> None:
        data = bytes(sample.payload.to_bytes())
        if len(data) > MAX_MESSAGE_BYTES:
            return self._drop("oversize")
        try:
            robot_id, tick, action = decode_action(data)
        except WireError:
            return self._drop("malformed")
        key_robot = str(sample.key_expr).split("/")[-2]
        if key_robot != str(robot_id):
            return self._drop("wrong_robot")
        with self.lock:
            link = self.links.get(robot_id)
            if link is None:
                self.counters["dropped_unknown_robot"] += 1
                return None
            if self.mode == "realtime":
                if tick < link.latest_tick:
                    self.counters["dropped_stale"] += 1
                    return None
                link.latest_tick, link.action = tick, action
                return None
            if link.waiting_tick != tick or link.action is not None:
                self.counters["dropped_stale"] += 1
                return None
            link.action = action
            link.arrived.set()
        return None

    def _on_liveliness(self, sample: Any) -> None:
        try:
            robot_id = int(str(sample.key_expr).split("/")[-1])
        except ValueError:
            return self._drop("bad_token")
        with self.lock:
            link = self.links.setdefault(robot_id, RobotLink("", {}))
            if str(sample.kind) == "SampleKind.DELETE":
                if link.present and not link.lost:
                    link.lost = True
                    event = {"event": "agent_lost", "robot": robot_id}
                    self.events.append(event)
                    self.event_pub.put(encode_info(event))
                link.arrived.set()
            else:
                link.present = True

    # --- lockstep ------------------------------------------------------------------------
    def start(self) -> None:
        """Before the first tick: start the agents (``on_ready``) and wait for all their tokens."""
        self.started = True
        if self.on_ready is not None:
            self.on_ready(dict(self.links))
        missing = self.wait_for_agents(self.startup_timeout_s)
        if missing:
            raise TimeoutError(f"agents for robots {missing} did not connect within {self.startup_timeout_s} s")
        self.wall_start = time.monotonic()

    def pace(self, t_s: float, period_s: float) -> None:
        """Realtime: hold simulated time ``t_s`` back to the wall clock times the factor."""
        ahead = self.wall_start + t_s / self.factor - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
        elif -ahead > period_s / self.factor:
            with self.lock:
                self.counters["overruns"] += 1

    def exchange(self, robot_id: int, obs: Observation) -> Action:
        if not self.started:
            self.start()
        link = self.links[robot_id]
        if link.lost:
            return STOP
        if self.mode == "realtime":
            return self._realtime(robot_id, link, obs)
        with self.lock:
            link.waiting_tick, link.action = obs.tick, None
            link.arrived.clear()
        # Re-sent until answered: a subscription may still be propagating; agents answer a repeated
        # tick with the action they already computed, so an agent never steps twice.
        message = encode_observation(robot_id, obs)
        self.clock.put(encode_info({"t_s": obs.t_s, "robot": robot_id, "tick": obs.tick}))
        deadline = time.monotonic() + self.deadline_s
        while True:
            self.publishers[robot_id].put(message)
            if link.arrived.wait(min(0.05, max(deadline - time.monotonic(), 0.0))) or time.monotonic() >= deadline:
                break
        with self.lock:
            action, link.waiting_tick = link.action, None
            if link.lost:
                return STOP
            if action is None:
                self.counters["late"] += 1
                return link.last
            link.last = action
        return action

    def _realtime(self, robot_id: int, link: RobotLink, obs: Observation) -> Action:
        """Publish and return at once: the robot keeps its latest action, whichever tick it answered."""
        self.pace(obs.t_s, link.info.control_period_s if link.info else 0.064)
        self.clock.put(encode_info({"t_s": obs.t_s, "robot": robot_id, "tick": obs.tick}))
        self.publishers[robot_id].put(encode_observation(robot_id, obs))
        with self.lock:
            if link.action is not None:
                link.last, link.action = link.action, None
            else:
                self.counters["no_new_action"] += 1
            return link.last

    def publish_frame(self, frame: Any) -> None:
        """A tracker frame on ``tb/S/tracker`` (for viewers and loggers)."""
        self.tracker.put(encode_info({"t_s": frame.t_s, "frame": frame.frame_number, "tracks": [
            {"id": int(t.track_id), "x_m": float(t.x_m), "y_m": float(t.y_m),
             "heading_rad": None if t.heading_rad is None else float(t.heading_rad)} for t in frame.tracks]}))

    @property
    def lost(self) -> list[int]:
        return sorted(r for r, link in self.links.items() if link.lost)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.token.undeclare()
        self.z.close()
        if self._dictionary is not None:
            self._dictionary.close()


class RemoteAgent:
    """The kernel-facing proxy for an agent that lives in another process."""

    def __init__(self, hub: LiveHub, controller: str, kwargs: dict[str, Any]) -> None:
        self.hub, self.link = hub, RobotLink(controller, kwargs)

    def reset(self, info: AgentInfo) -> None:
        self.robot_id = info.robot_id
        self.link.info = info
        self.hub.register(info.robot_id, self.link)

    def step(self, obs: Observation) -> Action:
        return self.hub.exchange(self.robot_id, obs)


def agent_command(link: RobotLink, robot_id: int, session_id: str, connect: str,
                  auth: tuple[str, str] | None = None) -> list[str]:
    cmd = [sys.executable, "-m", "agents", link.controller, "--robot", str(robot_id), "--session", session_id,
           "--connect", connect]
    return cmd + (["--user", auth[0], "--password", auth[1]] if auth else [])


class SpawnedAgents:
    """One OS process per robot, all cleaned up on exit, on error and on Ctrl-C."""

    def __init__(self) -> None:
        self.processes: list[subprocess.Popen] = []

    def start(self, commands: list[list[str]], log_dir: Path | None = None) -> None:
        for cmd in commands:
            out = open(log_dir / f"agent_{cmd[cmd.index('--robot') + 1]}.log", "w") if log_dir else subprocess.DEVNULL  # noqa: SIM115
            self.processes.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT))

    def stop(self) -> None:
        for p in self.processes:
            if p.poll() is None:
                p.terminate()
        deadline = time.monotonic() + 5
        for p in self.processes:
            with contextlib.suppress(subprocess.TimeoutExpired):
                p.wait(max(deadline - time.monotonic(), 0.1))
            if p.poll() is None:
                p.kill()
                p.wait()

    def __enter__(self) -> SpawnedAgents:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def testbed_command() -> str:
    """The ``testbed`` console script as a path a user can paste (it is often not on PATH: .venv/bin)."""
    script = Path(sys.executable).parent / "testbed"
    return str(script) if script.exists() else "testbed"


@dataclass
class LiveResult:
    summary_status: str
    counters: dict[str, int]
    lost: list[int]
    session_id: str
    reason: str = ""
    """Why a run that failed failed: the last line of its traceback (all of it is in logs/<run>.log)."""


def run_live(run: Any, out: Path, listen: str, agents: str = "spawn", deadline_s: float = 2.0,
             startup_timeout_s: float = 60.0, command: list[str] = (), spec: Any = None,
             session_id: str | None = None, on_hub: Any = None, mode: str = "lockstep", factor: float = 1.0,
             user: str | None = None, password: str | None = None, config_file: str | None = None,
             swistrack_port: int | None = None) -> LiveResult:
    """Run one run with every agent in its own process; write the results folder as ``testbed run`` would."""
    from runs.runner import assemble, execute, prepare, save_run
    from runs.scenarios.base import AGENT_FACTORY

    connect = listen
    hub = LiveHub(listen, session_id=session_id, deadline_s=deadline_s, startup_timeout_s=startup_timeout_s,
                  user=user, password=password, config_file=config_file, mode=mode, factor=factor)
    if on_hub is not None:
        on_hub(hub)
    spawned = SpawnedAgents()

    def ready(links: dict[int, RobotLink]) -> None:
        auth = (user, password or "") if user is not None else None
        commands = [agent_command(link, robot_id, hub.session_id, connect, auth)
                    for robot_id, link in sorted(links.items())]
        if agents == "spawn":
            (out / "logs").mkdir(parents=True, exist_ok=True)
            spawned.start(commands, out / "logs")
        else:
            print(f"session {hub.session_id}: start the {len(commands)} agents, e.g.:", flush=True)
            for cmd in commands:
                print("  " + " ".join([testbed_command(), "agent", *cmd[3:]]), flush=True)
    hub.on_ready = ready
    from testbed.tracking import FRAME_LISTENERS
    from tracker.swistrack import SwisTrackServer

    swistrack = SwisTrackServer(port=swistrack_port) if swistrack_port is not None else None
    listeners = (hub.publish_frame, *((swistrack.publish,) if swistrack else ()))
    token, frames_token = AGENT_FACTORY.set(hub.factory), FRAME_LISTENERS.set(listeners)
    try:
        _, shown = prepare(spec, out, list(command))
        _, result = execute(run)
        if "traceback" in result.extra and "TimeoutError" in result.extra["traceback"]:
            result.status = "error"
        elif hub.lost and result.status == "ok":
            result.status = "agent_lost"
        save_run(out, run, result)
        assemble(out, [run], shown)
        from runs.results import write_json
        write_json(out / "live_events.json", {"session": hub.session_id, "counters": dict(hub.counters),
                                              "lost_robots": hub.lost, "events": hub.events})
        reason = result.extra.get("traceback", "").strip().splitlines()[-1:] if result.status == "error" else []
        return LiveResult(result.status, dict(hub.counters), hub.lost, hub.session_id, "".join(reason))
    finally:
        AGENT_FACTORY.reset(token)
        FRAME_LISTENERS.reset(frames_token)
        spawned.stop()
        hub.close()
        if swistrack is not None:
            swistrack.close()
