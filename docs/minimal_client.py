"""A live-mode agent written from docs/protocol.md alone: plain zenoh and json, nothing of the testbed.

It drives its robot forward and turns away when any proximity reading says an obstacle is near (the
platform's proximity_near and proximity_rises_near from the info). Run it for each robot of a live
session started with ``testbed live ... --agents external``:

    python docs/minimal_client.py --session S --connect tcp/127.0.0.1:7447 --robot 0
"""

import argparse
import json
import secrets
import threading
import time

import zenoh


def drive(obs, robot_info):
    """The default controller: one Action's fields from one Observation."""
    platform = robot_info["platform"]
    near = [v > platform["proximity_near"] if platform["proximity_rises_near"] else v < platform["proximity_near"]
            for v in obs["proximity"]]
    speed = 0.5 * platform["max_wheel_speed_rad_s"]
    return {"wheels": [speed, -speed] if any(near) else [speed, speed], "tx": [], "leds": None}


def run(session, connect, robot, decide=drive, timeout_s=30.0):
    config = zenoh.Config()
    for key, value in (("mode", "peer"), ("scouting/multicast/enabled", False), ("scouting/gossip/enabled", False),
                       ("listen/endpoints", []), ("connect/endpoints", [connect])):
        config.insert_json5(key, json.dumps(value))
    z = zenoh.open(config)
    prefix, instance = f"tb/{session}", secrets.token_hex(4)
    deadline = time.monotonic() + timeout_s
    info = None
    while info is None:  # 1. query the info until it lists this robot
        for reply in z.get(f"{prefix}/info", timeout=2.0):
            if reply.ok is not None:
                candidate = json.loads(reply.ok.payload.to_bytes())
                info = candidate if str(robot) in candidate["robots"] else None
        if info is None and time.monotonic() > deadline:
            raise TimeoutError("no info for this robot: is the emulator running?")
        time.sleep(0.2 if info is None else 0)
    mine = info["robots"][str(robot)]
    accepted, done = threading.Event(), threading.Event()
    answers = z.declare_publisher(f"{prefix}/robot/{robot}/act")
    last = {"tick": -1, "action": None}

    def on_observation(sample):
        obs = json.loads(sample.payload.to_bytes())
        if not accepted.is_set() or obs["tick"] < last["tick"]:
            return
        if obs["tick"] > last["tick"]:  # a repeated tick gets the same answer; the controller steps once
            action = {"v": 2, "robot": robot, "tick": obs["tick"], **decide(obs, mine)}
            last.update(tick=obs["tick"], action=json.dumps(action).encode())
        answers.put(last["action"])

    def on_event(sample):
        event = json.loads(sample.payload.to_bytes())
        if event.get("robot") != robot or event.get("instance") != instance:
            return
        if event["event"] == "agent_accepted":
            accepted.set()
        elif event["event"] == "agent_refused":
            print(f"refused: {event['reason']}")
            done.set()

    def on_emulator(sample):
        if sample.kind == zenoh.SampleKind.DELETE:
            done.set()

    observations = z.declare_subscriber(f"{prefix}/robot/{robot}/obs", on_observation)  # 2. subscribe
    events = z.declare_subscriber(f"{prefix}/events", on_event)
    emulator = z.liveliness().declare_subscriber(f"{prefix}/emulator", on_emulator, history=True)
    z.put(f"{prefix}/join", json.dumps({"v": 2, "robot": robot, "instance": instance,
                                        "controller": "minimal_client", "version": "1"}))
    token = z.liveliness().declare_token(f"{prefix}/agent/{robot}/{instance}")  # 3. ready
    done.wait()  # 4. answer until the emulator leaves (its token goes)
    del observations, events, emulator, token
    z.close()


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--session", required=True)
    parser.add_argument("--connect", required=True)
    parser.add_argument("--robot", type=int, required=True)
    parser.add_argument("--timeout-s", type=float, default=30.0, help="how long to wait for the emulator")
    args = parser.parse_args()
    run(args.session, args.connect, args.robot, timeout_s=args.timeout_s)
