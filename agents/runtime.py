"""Run one controller as its own process against a live emulator (or a hardware bridge) over zenoh.

The process asks the queryable ``tb/S/info`` for its controller, keyword
arguments, platform, control period and random seed, announces itself on
``tb/S/join`` and declares its liveliness token ``tb/S/agent/<id>/<instance>``;
once the emulator accepts it (``agent_accepted`` on ``tb/S/events``) it
answers every Observation on ``tb/S/robot/<id>/obs`` with an Action on
``tb/S/robot/<id>/act``, tagged with the tick it answers. It exits when the
emulator's token ``tb/S/emulator`` goes away, and with an error if the
emulator refuses it (its robot has an agent already, or was lost). No simulator is imported here: the same
process drives a real robot through a bridge that speaks the same keys.
"""

from __future__ import annotations

import json
import re
import secrets
import sys
import time
from typing import Any

from agents import load_controller
from agents.api import AgentInfo
from agents.wire import (
    WireError,
    decode_info,
    decode_message,
    decode_observation,
    encode_action,
    encode_join,
    encode_report,
    platform_from_dict,
    rng_from_dict,
)


def zenoh_refusal(error: BaseException) -> str | None:
    """One line for an error zenoh raised (a bad endpoint, a port in use), without the Rust source paths;
    None for any other error."""
    if type(error).__name__ != "ZError" or not type(error).__module__.startswith("zenoh"):
        return None
    text = re.sub(r" at /\S+?\.rs:\d+\.?", "", str(error))
    text = re.sub(r'^Json5Err\(Message \{ msg: "(.*?)", location: .*$', r"\1", text)
    return "zenoh: " + " ".join(text.split())


def zenoh_config(listen: str | None = None, connect: str | None = None, user: str | None = None,
                 password: str | None = None, config_file: str | None = None,
                 dictionary_file: str | None = None) -> Any:
    """Peer mode, explicit endpoints and nothing else: multicast scouting and gossip off (gossip would
    connect the peers of a session to each other), and a session that only connects listens nowhere
    (zenoh's peers listen on a random port of every interface by default). Optional user/password (the
    listening side also needs ``dictionary_file``, lines of ``user:password``) or a full JSON5 file (for
    TLS: its ``transport/link/tls`` section)."""
    import zenoh

    conf = zenoh.Config.from_file(config_file) if config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps("peer"))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([listen] if listen else []))
    if connect:
        conf.insert_json5("connect/endpoints", json.dumps([connect]))
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password or ""))
    if dictionary_file is not None:
        conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(dictionary_file))
    return conf


def fetch_info(session: Any, key: str, robot: int, timeout_s: float) -> dict[str, Any]:
    """The run's info, once it lists ``robot`` (the emulator answers before its scenario is built)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for reply in session.get(key, timeout=2.0):
            if reply.ok is not None:
                info = decode_info(bytes(reply.ok.payload.to_bytes()))
                if str(robot) in info.get("robots", {}):
                    return info
        time.sleep(0.2)
    raise TimeoutError(f"no info for robot {robot} from {key} within {timeout_s} s: is the emulator running?")


def agent_version() -> str:
    """What the agent reports on joining: the package version it runs."""
    from importlib import metadata

    try:
        return f"testbed {metadata.version('testbed')}"
    except metadata.PackageNotFoundError:
        return "testbed (not installed)"


PASSWORD_VARIABLE = "TESTBED_ZENOH_PASSWORD"
"""Where an agent finds the session's password when ``--password`` is not given: the emulator puts it there
for the agents it spawns (a command line is visible to every user of a host)."""


class Refused(RuntimeError):
    """The emulator would not take this agent for its robot (another has it, or the robot was lost)."""


def run_agent(robot: int, session_id: str, connect: str, controller: str | None = None, timeout_s: float = 30.0,
              user: str | None = None, password: str | None = None, config_file: str | None = None) -> int:
    """Join the session as robot ``robot``'s agent and answer its observations until the emulator goes.

    Observations are taken from a channel on this thread (a callback and a hand-over to another thread
    cost a thread wake-up per tick); the emulator leaving, or refusing this agent, wakes it with a local
    message."""
    import zenoh

    prefix = f"tb/{session_id}"
    instance = secrets.token_hex(4)
    z = zenoh.open(zenoh_config(connect=connect, user=user, password=password, config_file=config_file))
    try:
        info = fetch_info(z, f"{prefix}/info", robot, timeout_s)
        mine = info["robots"][str(robot)]
        name = controller or mine["controller"]
        if name != mine["controller"]:
            print(f"error: robot {robot} runs {mine['controller']!r}, not {name!r}", file=sys.stderr)
            return 2
        if mine.get("state", "waiting") != "waiting":
            raise Refused(f"refused: robot {robot} is {mine['state']} (the emulator takes one agent per robot, "
                          "and none for a robot whose agent was lost)")
        agent = load_controller(name, **mine["kwargs"])
        agent.reset(AgentInfo(robot_id=robot, platform=platform_from_dict(mine["platform"]),
                              control_period_s=mine["control_period_s"], params=mine.get("params", {}),
                              rng=rng_from_dict(mine["rng_seed"]), rng_seed=mine["rng_seed"]))
        obs_key = f"{prefix}/robot/{robot}/obs"
        publisher = z.declare_publisher(f"{prefix}/robot/{robot}/act", express=True)
        observations = z.declare_subscriber(obs_key)
        state = {"accepted": False, "refused": "", "gone": False}

        def wake() -> None:
            z.put(obs_key, b"", allowed_destination=zenoh.Locality.SESSION_LOCAL)

        def on_event(sample: Any) -> None:
            try:
                event = decode_message(bytes(sample.payload.to_bytes()), "event")
            except WireError:
                return
            if event.get("robot") != robot or event.get("instance") != instance:
                return
            if event.get("event") == "agent_accepted":
                state["accepted"] = True
            elif event.get("event") == "agent_refused":
                state["refused"] = str(event.get("reason", "refused"))
                wake()

        def on_emulator(sample: Any) -> None:
            if sample.kind == zenoh.SampleKind.DELETE:
                state["gone"] = True
                wake()
        def on_report(query: Any) -> None:
            """After the run the emulator asks what the scenario reads of the agent (its metrics)."""
            report = agent.report() if hasattr(agent, "report") else {}
            query.reply(f"{prefix}/robot/{robot}/report", encode_report(robot, report))
        reports = z.declare_queryable(f"{prefix}/robot/{robot}/report", on_report)
        events = z.declare_subscriber(f"{prefix}/events", on_event)
        watch = z.liveliness().declare_subscriber(f"{prefix}/emulator", on_emulator, history=True)
        z.put(f"{prefix}/join", encode_join(robot, instance, name, agent_version()))
        token = z.liveliness().declare_token(f"{prefix}/agent/{robot}/{instance}")  # ready: subscribed first
        malformed = 0
        last_tick, last_action = -1, b""
        while True:
            sample = observations.recv()
            data = bytes(sample.payload.to_bytes())
            if state["refused"]:
                has = "lost robot" if state["refused"] == "lost" else "another agent for robot"
                raise Refused(f"refused: the emulator has {has} {robot}")
            if state["gone"]:
                break
            if not data or not state["accepted"]:  # a wake-up; or too early: the observation is re-sent
                continue
            try:
                image = sample.attachment.to_bytes() if sample.attachment is not None else None
                target, obs = decode_observation(data, image)
            except WireError:
                malformed += 1
                continue
            if target != robot or obs.tick < last_tick:
                malformed += 1
                continue
            if obs.tick > last_tick:  # a repeated tick gets the same answer again, the agent steps once
                last_tick, last_action = obs.tick, encode_action(robot, obs.tick, agent.step(obs))
            publisher.put(last_action)
        del observations, events, watch, token, reports
        return 0
    finally:
        z.close()
