"""docs/schemas/: a JSON Schema per payload of docs/protocol.md. What the emulator and the agents send
validates; what the schemas refuse, the decoders refuse too. Real zenoh sessions on loopback."""

import json
import os
import threading
import time
from pathlib import Path

import jsonschema
import pytest

from agents.api import Action, Observation, RxFrame, TxFrame
from agents.wire import (
    WireError,
    decode_action,
    decode_observation,
    encode_action,
    encode_join,
    encode_observation,
    encode_report,
)
from runs.live import run_live
from runs.scenarios import expand
from runs.spec import load_experiment
from tests.test_live import agent_process, free_port, spec_file, stop

SCHEMAS = Path(__file__).resolve().parents[1] / "docs/schemas"


def schema(name: str) -> dict:
    return json.loads((SCHEMAS / f"{name}.json").read_text())


def valid(name: str, payload: bytes | dict) -> bool:
    obj = json.loads(payload) if isinstance(payload, bytes) else payload
    try:
        jsonschema.validate(obj, schema(name))
        return True
    except jsonschema.ValidationError:
        return False


def test_every_schema_is_a_valid_json_schema():
    names = sorted(p.stem for p in SCHEMAS.glob("*.json"))
    assert names == ["action", "clock", "event", "info", "join", "live_events", "observation", "report", "scene",
                     "tracker", "world"]
    for name in names:
        jsonschema.Draft202012Validator.check_schema(schema(name))


def test_encoded_observations_and_actions_validate():
    obs = Observation(t_s=0.3, tick=7, proximity=(67.19, 4095.0), floor=(1000.0,), wheel_steps=(-3, 12),
                      rx=(RxFrame(b"\x00\xff", 3, -61.0, 0.25),), neighbours=((2, 0.1, -0.2),), laser=(1.0, 2.0),
                      fiducials=((4, 1.0, 0.5, 0.1),), camera_pan_rad=-0.75)
    assert valid("observation", encode_observation(2, obs))
    assert valid("observation", encode_observation(2, Observation(0.0, 0, (), (), (0, 0), fiducials=None)))
    assert valid("action", encode_action(2, 7, Action(wheels=(1.5, -2.25), tx=(TxFrame(b"ab", 5),), leds=(1, 0))))
    assert valid("action", encode_action(0, 7, Action(wheels=(0.0, 0.0), camera_pan_rad_s=0.35)))


@pytest.mark.parametrize("payload", [
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0]},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 2e6]},
    {"v": 2, "robot": "0", "tick": 1, "wheels": [1.0, 1.0]},
    {"v": 1, "robot": 0, "tick": 1, "wheels": [1.0, 1.0]},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "tx": [{"payload": "zz", "destination": 1}]},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "tx": [{"payload": "ab", "destination": 70000}]},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "tx": [{"payload": "", "destination": 1}] * 17},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "leds": [1.5]},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "camera_pan_rad_s": "left"},
    {"v": 2, "robot": 0, "tick": 1, "wheels": [1.0, 1.0], "camera_pan_rad_s": 2e6},
])
def test_actions_the_schema_refuses_the_decoder_refuses(payload):
    assert not valid("action", payload)
    with pytest.raises(WireError):
        decode_action(json.dumps(payload).encode())


@pytest.mark.parametrize("change", [
    {"wheel_steps": [1]}, {"tick": "3"}, {"neighbours": [[1, 0.1]]}, {"fiducials": [[1, 0.1, 0.2]]},
    {"laser": ["far"]}, {"camera_pan_rad": "rear"}, {"camera_pan_rad": None},
    {"camera": {"height_px": 2, "width_px": 2, "channels": 3, "encoding": "bgr8"}},
])
def test_observations_the_schema_refuses_the_decoder_refuses(change):
    good = json.loads(encode_observation(0, Observation(0.0, 0, (1.0,), (1.0,), (0, 0))))
    bad = {**good, **change}
    if "camera" not in change:
        assert not valid("observation", bad)
    with pytest.raises(WireError):  # a camera field without its attachment is refused too
        decode_observation(json.dumps(bad).encode())


def test_what_a_live_run_sends_validates(tmp_path):
    """Every message on tb/S/** during a short live run with two agents, the info, the tracker frame format
    and live_events.json, each against its schema."""
    import zenoh

    from agents.runtime import zenoh_config
    from tracker.frames import Track, TrackerFrame
    spec = spec_file(tmp_path, duration=2.0, robots=2)
    spec.write_text(spec.read_text() + "messages = true\n")  # the world states carry radio lines then
    port, session = free_port(), "schema" + os.urandom(4).hex()
    experiment = load_experiment(spec)
    result = {}
    thread = threading.Thread(daemon=True, target=lambda: result.update(live=run_live(
        expand(experiment)[0], tmp_path / "live", f"tcp/127.0.0.1:{port}", agents="external", spec=experiment,
        session_id=session, on_hub=lambda hub: result.update(hub=hub))))
    thread.start()
    seen: dict[str, list[bytes]] = {}
    deadline = time.monotonic() + 30
    while "hub" not in result and time.monotonic() < deadline:
        time.sleep(0.02)
    z = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
    prefix = f"tb/{session}"
    sub = z.declare_subscriber(f"{prefix}/**", lambda s: seen.setdefault(
        str(s.key_expr)[len(prefix) + 1:].split("/")[-1], []).append(bytes(s.payload.to_bytes())))
    agents = [agent_process(r, session, port) for r in range(2)]
    try:
        info = None
        while info is None and time.monotonic() < deadline:
            for reply in z.get(f"{prefix}/info", timeout=2.0):
                if reply.ok is not None and len(json.loads(reply.ok.payload.to_bytes())["robots"]) == 2:
                    info = json.loads(reply.ok.payload.to_bytes())
        assert info is not None and valid("info", info), info
        scenes = [json.loads(r.ok.payload.to_bytes()) for r in z.get(f"{prefix}/scene", timeout=2.0) if r.ok]
        assert len(scenes) == 1 and valid("scene", scenes[0]), scenes
        result["hub"].publish_frame(TrackerFrame(1.0, 3, (Track(0, 0.5, 0.25), Track(1, 1.0, 0.5, 0.1))))
        thread.join(timeout=120)
    finally:
        del sub
        z.close()
        stop(agents)
    assert result["live"].summary_status == "ok"
    # what the emulator sends (a peer of the session does not see the agents' actions and joins: the
    # emulator does not forward between peers; those are checked through their encoders above and below)
    for key, name in (("obs", "observation"), ("clock", "clock"), ("events", "event"), ("tracker", "tracker"),
                      ("world", "world")):
        assert seen.get(key), (key, sorted(seen))
        for payload in seen[key]:
            assert valid(name, payload), (name, payload[:300])
    kinds = {json.loads(p)["event"] for p in seen["events"]}
    assert {"agent_accepted", "run_end"} <= kinds
    events = json.loads((tmp_path / "live/live_events.json").read_text())
    assert valid("live_events", events)
    for robot, agent in events["agents"].items():  # what each agent said on tb/S/join
        assert valid("join", encode_join(int(robot), agent["instance"], agent["controller"], agent["version"]))
    assert valid("report", encode_report(0, {"detections": [None, [1.0, 2.0, 3.0]]}))


def test_a_world_state_with_radio_lines_validates():
    """What tb/S/world carries when messages are recorded, from a real world with a radio (a live run samples
    its states by wall time, so whether one of them falls in a frame's 0.3 s is chance)."""
    from radio.config import RadioConfig
    from radio.network import RadioNetwork
    from runs.live import recent_radio_lines
    from runs.view.scene import world_state
    from testbed.arena import Arena
    from testbed.platforms import EPUCK
    from testbed.world import World

    world = World(Arena(), 1)
    network = RadioNetwork(world.env, RadioConfig(), world.streams.get, record=True)
    world.attach_radio(network)
    for x in (0.3, 0.6, 0.9):
        world.add_robot(EPUCK, (x, 0.45, 0.0))
    world.at(0.5, lambda t: network.send(0, b"beacon"))
    world.run(0.52)
    state = {"v": 2, **world_state(world), "scene": 0, "radio": recent_radio_lines(network.messages, world.env.now)}
    assert [line[:3] for line in state["radio"]] == [[0, 1, "received"], [0, 2, "received"]]
    assert valid("world", state)
    assert not valid("world", {**state, "radio": [[0, 1, "lost", 0.1]]})

