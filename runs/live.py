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

One agent per robot: the first liveliness token for a robot is accepted, any
other (a duplicate, a replacement for a lost robot) refused. What a scenario
reads of a controller (``agent.report()``) the proxy asks the agent for over
``tb/S/robot/<id>/report``; a camera image travels as the Observation's raw
attachment. ``docs/protocol.md`` is the contract.

A robot whose agent's liveliness token disappears is stopped (wheels 0, for
good), the run's status becomes ``agent_lost``, and the run goes on. Every
malformed or unexpected message (undecodable, unknown robot, stale tick,
oversize) is dropped and counted; counts and events go to
``live_events.json`` beside the results, never into the tables (which stay
comparable with in-process runs). Tracker frames go out on ``tb/S/tracker``
and, with ``swistrack_port``, to SwisTrack clients over TCP (loopback);
events (accepted, refused and lost agents, the run's end) on ``tb/S/events``.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from agents.api import STOP, Action, AgentInfo, Observation
from agents.runtime import PASSWORD_VARIABLE, zenoh_config
from agents.wire import (
    MAX_MESSAGE_BYTES,
    WireError,
    decode_action,
    decode_message,
    decode_report,
    encode_info,
    encode_observation,
    image_attachment,
    platform_to_dict,
)
from runs.kernels import warm_all
from runs.results import write_json
from runs.runner import assemble, execute, prepare, save_run
from runs.scenarios.base import AGENT_FACTORY
from runs.view.live_source import LiveSource
from runs.view.replay import RADIO_LINE_S, RADIO_LINES_MAX
from runs.view.scene import arena_json, scene_of, world_state
from runs.view.server import ViewServer
from testbed.tracking import FRAME_LISTENERS
from testbed.world import WORLD_LISTENERS
from tracker.swistrack import SwisTrackServer

CLOCK_PERIOD_S = 0.1
"""Simulated seconds between messages on tb/S/clock."""
RESEND_S = 0.05
"""Wall time after which an unanswered Observation is published again."""
REPORT_TIMEOUT_S = 30.0
"""How long the emulator waits for an agent's end-of-run report."""
VIEW_PERIOD_S = 0.1
"""Simulated seconds between world states on tb/S/world (for viewers)."""
VIEW_MAX_HZ = 25.0
"""At most this many world states a wall second: a lockstep run far faster than real time is sampled."""
ACTION_QUEUE = 1 << 17
"""Messages the action channel holds before zenoh's receiving thread would wait for the simulation."""


@dataclass
class RobotLink:
    controller: str
    kwargs: dict[str, Any]
    info: AgentInfo | None = None
    waiting_tick: int | None = None
    action: Action | None = None
    last: Action = STOP
    present: bool = False
    lost: bool = False
    latest_tick: int = -1
    """Realtime: the newest tick an action answered (older ones are stale)."""
    observed_tick: int = -1
    """The newest tick whose Observation went to the agent."""
    instance: str | None = None
    """The accepted agent's instance id (from its token ``tb/S/agent/<id>/<instance>``)."""


class LiveHub:
    """The emulator's zenoh side: publishers, the action subscriber, liveliness, the info queryable."""

    def __init__(self, listen: str, session_id: str | None = None, deadline_s: float = 2.0,
                 startup_timeout_s: float = 60.0, user: str | None = None, password: str | None = None,
                 config_file: str | None = None, mode: str = "lockstep", factor: float = 1.0) -> None:
        import zenoh

        if mode not in ("lockstep", "realtime"):
            raise ValueError(f"mode must be lockstep or realtime, got {mode!r}")
        self._delete = zenoh.SampleKind.DELETE  # a liveliness token gone (compared by value)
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
        self.world_pub = self.z.declare_publisher(f"{self.prefix}/world")
        self.scene: dict[str, Any] | None = None
        """The run's scene (``runs.view.scene``), answered on tb/S/scene for viewers."""
        self.scene_queryable = self.z.declare_queryable(f"{self.prefix}/scene", self._on_scene_query)
        self.world: Any = None
        self._view_last = (0.0, 0.0)  # (wall, simulated) time of the last world state sent
        # Actions are taken from a channel on the simulation's thread: a callback handing each over through
        # an Event cost a thread wake-up per tick. The channel is large enough that a flood of junk never
        # holds zenoh's receiving thread back; wake-ups (a deadline, a lost agent) arrive on it as messages
        # on a key of its own that never leaves this process.
        import zenoh

        self._wake_key = f"{self.prefix}/robot/_wake/act"
        self._wake_payload = secrets.token_bytes(8)
        self._local = zenoh.Locality.SESSION_LOCAL
        self.actions = self.z.declare_subscriber(f"{self.prefix}/robot/*/act",
                                                 zenoh.handlers.FifoChannel(ACTION_QUEUE))
        self._waiting_since: float | None = None
        self._closing = threading.Event()
        self._watchdog = threading.Thread(target=self._watch, daemon=True, name="live-watchdog")
        self._watchdog.start()
        self.reports: dict[int, dict[str, Any]] = {}
        self.joined: dict[str, dict[str, Any]] = {}
        """What each agent instance reported on joining (robot, controller, version), by instance."""
        self.now_s = 0.0
        self.clock_next_s = 0.0
        self.join = self.z.declare_subscriber(f"{self.prefix}/join", self._on_join)
        self.liveliness = self.z.liveliness().declare_subscriber(f"{self.prefix}/agent/*/*", self._on_liveliness,
                                                                 history=True)

    # --- proxies -------------------------------------------------------------------
    def factory(self, controller: str, **kwargs: Any) -> RemoteAgent:
        return RemoteAgent(self, controller, kwargs)

    def register(self, robot_id: int, link: RobotLink) -> None:
        with self.lock:
            existing = self.links.get(robot_id)
            if existing is not None:  # a token seen before the scenario built its agents
                link.present, link.instance = existing.present, existing.instance
            self.links[robot_id] = link
        self.publishers[robot_id] = self.z.declare_publisher(f"{self.prefix}/robot/{robot_id}/obs", express=True)

    def info(self) -> dict[str, Any]:
        robots = {}
        for robot_id, link in sorted(self.links.items()):
            if link.info is None:
                continue
            robots[str(robot_id)] = {"controller": link.controller, "kwargs": link.kwargs,
                                     "platform": platform_to_dict(link.info.platform),
                                     "control_period_s": link.info.control_period_s, "params": link.info.params,
                                     "rng_seed": link.info.rng_seed,
                                     "radio_payload_limit_bytes": link.info.radio_payload_limit_bytes,
                                     "state": "lost" if link.lost else "running" if link.present else "waiting"}
        return {"session": self.session_id, "mode": self.mode, "deadline_s": self.deadline_s, "robots": robots}

    def event(self, kind: str, **fields: Any) -> None:
        """Record an event for live_events.json and publish it on tb/S/events (call with the lock held)."""
        event = {"event": kind, **fields}
        self.events.append(event)
        self.event_pub.put(encode_info(event))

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

    def _on_scene_query(self, query: Any) -> None:
        if self.scene is not None:
            query.reply(f"{self.prefix}/scene", encode_info(self.scene))

    # --- viewers -----------------------------------------------------------------------
    def watch(self, world: Any) -> None:
        """Publish ``world``'s state on tb/S/world every VIEW_PERIOD_S simulated (a ``WORLD_LISTENERS``
        entry: the newest world is the run's, a scenario's earlier ones are left alone)."""
        self.world = world
        if self.scene is not None:  # the arena the run is in (a scenario may build it only now)
            self.scene = {**self.scene, "arena": arena_json(world.arena), "version": self.scene["version"] + 1}
        world.every(VIEW_PERIOD_S, lambda t_s, w=world: self.publish_world(w))

    def publish_world(self, world: Any) -> None:
        """One world state for viewers, unless one went out less than 1 / VIEW_MAX_HZ wall seconds ago."""
        wall, sim = time.monotonic(), world.env.now
        last_wall, last_sim = self._view_last
        if world is not self.world or (last_wall and wall - last_wall < 1.0 / VIEW_MAX_HZ):
            return
        state = world_state(world, rtf=(sim - last_sim) / (wall - last_wall) if last_wall else None)
        state["scene"] = self.scene["version"] if self.scene is not None else 0
        radio = getattr(world.radio, "messages", None)
        if radio:
            state["radio"] = recent_radio_lines(radio, sim)
        self._view_last = (wall, sim)
        self.world_pub.put(encode_info(state))

    def _drop(self, reason: str) -> None:
        with self.lock:
            self.counters[f"dropped_{reason}"] += 1

    def wake(self) -> None:
        """Wake the simulation's thread from its wait for an action (any thread)."""
        self.z.put(self._wake_key, self._wake_payload, allowed_destination=self._local)

    def _watch(self) -> None:
        """While an exchange waits, wake it every RESEND_S so it can re-send or give up at its deadline."""
        while not self._closing.wait(0.01):
            since = self._waiting_since
            if since is not None and time.monotonic() - since >= RESEND_S:
                self.wake()

    def _take(self, sample: Any) -> bool:
        """One message from the action channel: True for a wake-up, else validated and kept or counted."""
        if str(sample.key_expr) == self._wake_key:
            if bytes(sample.payload.to_bytes()) == self._wake_payload:
                return True
            self._drop("unknown_robot")
            return False
        self._on_action(sample)
        return False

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
            limit = link.info.radio_payload_limit_bytes if link.info is not None else None
            if limit is not None and any(len(f.payload) > limit for f in action.tx):  # the radio would refuse
                kept = tuple(f for f in action.tx if len(f.payload) <= limit)
                self.counters["dropped_oversize_frame"] += len(action.tx) - len(kept)
                action = replace(action, tx=kept)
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
        return None

    def _on_join(self, sample: Any) -> None:
        try:
            join = decode_message(bytes(sample.payload.to_bytes()), "join")
            instance, robot = str(join["instance"]), int(join["robot"])
        except (WireError, KeyError, TypeError, ValueError):
            return self._drop("bad_join")
        with self.lock:
            if len(self.joined) < 4 * max(len(self.links), 1) + 64:  # a flood of joins cannot grow it for ever
                self.joined[instance] = {"robot": robot, "controller": str(join.get("controller", ""))[:64],
                                         "version": str(join.get("version", ""))[:64]}

    def _on_liveliness(self, sample: Any) -> None:
        """One agent per robot: the first token for a robot is accepted; another while it runs, or any after
        it was lost, is refused (an event the refused agent reads, and exits on)."""
        *_, robot_text, instance = str(sample.key_expr).split("/")
        try:
            robot_id = int(robot_text)
        except ValueError:
            return self._drop("bad_token")
        with self.lock:
            link = self.links.setdefault(robot_id, RobotLink("", {}))
            if sample.kind == self._delete:
                if instance == link.instance and link.present and not link.lost:
                    link.lost = True
                    self.event("agent_lost", robot=robot_id, instance=instance, t_s=self.now_s,
                               tick=link.observed_tick)
                    self.wake()
            elif link.instance is None and not link.lost:
                link.instance, link.present = instance, True
                self.event("agent_accepted", robot=robot_id, instance=instance)
            elif instance != link.instance:
                reason = "lost" if link.lost else "duplicate"
                self.counters[f"refused_{reason}"] += 1
                self.event("agent_refused", robot=robot_id, instance=instance, reason=reason)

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

    def tick_clock(self, t_s: float) -> None:
        """Simulated time on tb/S/clock for viewers and tests, at most every CLOCK_PERIOD_S of it (agents
        need none: each Observation has its t_s; one message per exchange cost every subscriber N times the
        traffic)."""
        self.now_s = t_s
        if t_s >= self.clock_next_s:
            self.clock.put(encode_info({"t_s": t_s}))
            self.clock_next_s = t_s + CLOCK_PERIOD_S

    def exchange(self, robot_id: int, obs: Observation) -> Action:
        if not self.started:
            self.start()
        link = self.links[robot_id]
        if link.lost:
            return STOP
        if self.mode == "realtime":
            return self._realtime(robot_id, link, obs)
        with self.lock:
            link.waiting_tick, link.observed_tick, link.action = obs.tick, obs.tick, None
        # Re-sent until answered: a subscription may still be propagating; agents answer a repeated
        # tick with the action they already computed, so an agent never steps twice.
        message, image = encode_observation(robot_id, obs), image_attachment(obs)
        self.tick_clock(obs.t_s)
        start = time.monotonic()
        deadline, resend = start + self.deadline_s, start + RESEND_S
        self.publishers[robot_id].put(message, attachment=image)
        self._waiting_since = start
        try:
            while link.action is None and not link.lost:
                if not self._take(self.actions.recv()):
                    continue
                now = time.monotonic()
                if now >= deadline:
                    break
                if now >= resend:
                    self.publishers[robot_id].put(message, attachment=image)
                    resend, self._waiting_since = now + RESEND_S, now
        finally:
            self._waiting_since = None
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
        self.tick_clock(obs.t_s)
        link.observed_tick = obs.tick
        self.publishers[robot_id].put(encode_observation(robot_id, obs), attachment=image_attachment(obs))
        self.drain()  # whatever arrived since the last tick
        with self.lock:
            if link.action is not None:
                link.last, link.action = link.action, None
            else:
                self.counters["no_new_action"] += 1
            return link.last

    def drain(self) -> None:
        """Take every message waiting in the action channel (realtime ticks; and at the end of a run, so
        what arrived after the last exchange is counted too)."""
        while (sample := self.actions.try_recv()) is not None:
            self._take(sample)

    def publish_frame(self, frame: Any) -> None:
        """A tracker frame on ``tb/S/tracker`` (for viewers and loggers)."""
        self.tracker.put(encode_info({"t_s": frame.t_s, "frame": frame.frame_number, "tracks": [
            {"id": int(t.track_id), "x_m": float(t.x_m), "y_m": float(t.y_m),
             "heading_rad": None if t.heading_rad is None else float(t.heading_rad)} for t in frame.tracks]}))

    def report(self, robot_id: int) -> dict[str, Any]:
        """What robot ``robot_id``'s agent reports now: asked every time, as a scenario may read it during
        the run too (in lockstep every agent has answered every tick before now, so it reports what an
        in-process agent would). A lost agent's is the last it gave (nothing if it never gave one)."""
        if not self.links[robot_id].lost:
            for reply in self.z.get(f"{self.prefix}/robot/{robot_id}/report", timeout=REPORT_TIMEOUT_S):
                if reply.ok is not None:
                    with contextlib.suppress(WireError):
                        self.reports[robot_id] = decode_report(bytes(reply.ok.payload.to_bytes()))
                    break
        return self.reports.get(robot_id, {})

    def drivers(self) -> dict[str, dict[str, Any]]:
        """Per robot, what drove it: the accepted agent's instance and what it reported on joining."""
        with self.lock:
            return {str(r): {"instance": link.instance, **self.joined.get(link.instance or "", {})}
                    for r, link in sorted(self.links.items()) if link.instance is not None}

    @property
    def lost(self) -> list[int]:
        return sorted(r for r, link in self.links.items() if link.lost)

    def close(self) -> None:
        self._closing.set()
        with contextlib.suppress(Exception):
            self.token.undeclare()
        self.z.close()
        if self._dictionary is not None:
            self._dictionary.close()


def recent_radio_lines(messages: list[tuple], now_s: float) -> list[list]:
    """The data frames of a network's message log (``radio.network.MESSAGE_COLUMNS``) that reached a receiver
    in the last RADIO_LINE_S: [source, receiver, fate, age_s], newest last, at most RADIO_LINES_MAX."""
    lines = []
    for t_s, _, _, kind, source, _, receiver, _, fate, *_ in reversed(messages):
        if now_s - t_s > RADIO_LINE_S or len(lines) >= RADIO_LINES_MAX:
            break
        if kind == "data" and receiver != "":
            lines.append([source, receiver, fate, round(now_s - t_s, 4)])
    return lines[::-1]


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

    def report(self) -> dict[str, Any]:
        """The agent's end-of-run ``report()``, asked over zenoh (what the scenario's metrics read)."""
        return self.hub.report(self.robot_id)


def agent_command(link: RobotLink, robot_id: int, session_id: str, connect: str, user: str | None = None) -> list[str]:
    """An agent's command line: it holds no password (a command line is visible to every user of a host)."""
    cmd = [sys.executable, "-m", "agents", link.controller, "--robot", str(robot_id), "--session", session_id,
           "--connect", connect]
    return cmd + (["--user", user] if user is not None else [])


class SpawnedAgents:
    """One OS process per robot, all cleaned up on exit, on error and on Ctrl-C."""

    def __init__(self) -> None:
        self.processes: list[subprocess.Popen] = []

    def start(self, commands: list[list[str]], log_dir: Path | None = None, env: dict[str, str] | None = None) -> None:
        environment = {**os.environ, **env} if env else None
        for cmd in commands:
            out = open(log_dir / f"agent_{cmd[cmd.index('--robot') + 1]}.log", "w") if log_dir else subprocess.DEVNULL  # noqa: SIM115
            self.processes.append(subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                                   env=environment))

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


VIEW_LINGER_S = 1.0
"""With a viewer, how long the emulator stays after the run so the page sees its end."""


def start_viewer(session_id: str, connect: str, port: int) -> tuple[Any, Any]:
    """A page that follows this run (``testbed live --view``): a ``LiveSource`` and its ``ViewServer``."""
    source = LiveSource(session_id, connect)
    try:
        server = ViewServer(source, True, "127.0.0.1", port)
    except BaseException:
        source.close()
        raise
    print(f"view at {server.url}", flush=True)
    return server, source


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
             swistrack_port: int | None = None, view_port: int | None = None) -> LiveResult:
    """Run one run with every agent in its own process; write the results folder as ``testbed run`` would.

    ``view_port``: also serve a page that follows the run (``runs.view``) on loopback, 0 for any free port."""

    connect = listen
    warm_all()  # numba's first load (or compile) here, not in the first tick's exchange
    hub = LiveHub(listen, session_id=session_id, deadline_s=deadline_s, startup_timeout_s=startup_timeout_s,
                  user=user, password=password, config_file=config_file, mode=mode, factor=factor)
    hub.scene = scene_of(run, f"live session {hub.session_id}: {run.scenario}, run {run.run_id} (seed {run.seed})")
    if on_hub is not None:
        on_hub(hub)
    viewer = start_viewer(hub.session_id, connect, view_port) if view_port is not None else None
    spawned = SpawnedAgents()

    def ready(links: dict[int, RobotLink]) -> None:
        commands = [agent_command(link, robot_id, hub.session_id, connect, user)
                    for robot_id, link in sorted(links.items())]
        if agents == "spawn":  # the password reaches them in their environment, never on a command line
            (out / "logs").mkdir(parents=True, exist_ok=True)
            spawned.start(commands, out / "logs", {PASSWORD_VARIABLE: password or ""} if user is not None else None)
        else:
            print(f"session {hub.session_id}: start the {len(commands)} agents, e.g.:", flush=True)
            for cmd in commands:
                print("  " + " ".join([testbed_command(), "agent", *cmd[3:]]), flush=True)
            if user is not None:
                print(f"  (each with {PASSWORD_VARIABLE} set to the password, or --password)", flush=True)
    hub.on_ready = ready
    swistrack = SwisTrackServer(port=swistrack_port) if swistrack_port is not None else None
    listeners = (hub.publish_frame, *((swistrack.publish,) if swistrack else ()))
    token, frames_token = AGENT_FACTORY.set(hub.factory), FRAME_LISTENERS.set(listeners)
    worlds_token = WORLD_LISTENERS.set((hub.watch,))
    try:
        transport = {"kind": "live", "agents": agents, "mode": mode, "factor": factor, "deadline_s": deadline_s}
        _, shown = prepare(spec, out, list(command), transport=transport)
        _, result = execute(run)  # an exception (agents that never connected too) is status "error" already
        if hub.lost and result.status == "ok":
            result.status = "agent_lost"
        save_run(out, run, result)
        assemble(out, [run], shown)
        hub.drain()
        reason = result.extra.get("traceback", "").strip().splitlines()[-1:] if result.status == "error" else []
        with hub.lock:
            hub.event("run_end", status=result.status, t_s=hub.now_s, reason="".join(reason))
        write_json(out / "live_events.json", {"session": hub.session_id, "transport": transport,
                                              "agents": hub.drivers(), "counters": dict(hub.counters),
                                              "lost_robots": hub.lost, "events": hub.events})
        return LiveResult(result.status, dict(hub.counters), hub.lost, hub.session_id, "".join(reason))
    finally:
        AGENT_FACTORY.reset(token)
        FRAME_LISTENERS.reset(frames_token)
        WORLD_LISTENERS.reset(worlds_token)
        spawned.stop()
        if viewer is not None:
            time.sleep(VIEW_LINGER_S)  # the page gets the last state and the run's end
            viewer[0].close()
            viewer[1].close()
        hub.close()
        if swistrack is not None:
            swistrack.close()
