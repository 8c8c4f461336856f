"""The live protocol as an outside client meets it: the minimal client of docs/, junk and forgeries, one agent
per robot, what the results record, no secrets on stdout. Real zenoh sessions on loopback."""

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from agents.wire import WireError, decode_action, decode_info, decode_observation
from runs.cli import main
from tests.test_live import PATIENT_START_S, agent_process, digest, free_port, spec_file, start_external, stop

ROOT = Path(__file__).resolve().parents[1]


def minimal_client():
    sys.path.insert(0, str(ROOT / "docs"))
    try:
        import minimal_client
    finally:
        sys.path.pop(0)
    return minimal_client


@pytest.mark.parametrize("decode", [decode_action, decode_observation, decode_info])
def test_payloads_nested_deeper_than_the_parser_are_malformed_not_a_crash(decode):
    for junk in (b"[" * 5000, b'{"v": 2, "x": ' + b"[" * 5000 + b"]" * 5000 + b"}", b"{" * 5000):
        with pytest.raises(WireError):
            decode(junk)


def test_the_minimal_client_in_docs_drives_a_live_run(tmp_path):
    """docs/minimal_client.py, run as a plain script (no project imports), completes a lockstep run."""
    spec = spec_file(tmp_path, duration=5.0, robots=2)
    port, session = free_port(), "mini" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    clients = [subprocess.Popen([sys.executable, str(ROOT / "docs/minimal_client.py"), "--session", session,
                                 "--connect", f"tcp/127.0.0.1:{port}", "--robot", str(r),
                                 "--timeout-s", str(PATIENT_START_S)], cwd=ROOT / "docs",
                                env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for r in range(2)]
    thread.join(timeout=120)
    outputs = [c.communicate(timeout=30) for c in clients]
    assert not thread.is_alive() and all(c.returncode == 0 for c in clients), outputs
    live = result["live"]
    assert live.summary_status == "ok" and live.counters.get("late", 0) == 0, live
    import pandas as pd
    robots = pd.read_csv(tmp_path / "live/robots.csv")
    assert (robots.distance_m > 0.1).all()
    events = json.loads((tmp_path / "live/live_events.json").read_text())
    assert {a["controller"] for a in events["agents"].values()} == {"minimal_client"}


def test_an_oversize_frame_is_dropped_and_counted_and_the_run_goes_on(tmp_path):
    """29 bytes where the radio takes 28: the frame goes, the rest of the action stays, the run is ok."""
    client = minimal_client()
    spec = spec_file(tmp_path, duration=3.0, robots=2)
    port, session = free_port(), "big" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port)

    def oversize(obs, info):
        action = client.drive(obs, info)
        return {**action, "tx": [{"payload": "ab" * 29, "destination": 65535},
                                 {"payload": "ab" * 3, "destination": 65535}]}
    workers = [threading.Thread(target=client.run, daemon=True,
                                args=(session, f"tcp/127.0.0.1:{port}", r, oversize, PATIENT_START_S))
               for r in range(2)]
    for w in workers:
        w.start()
    thread.join(timeout=120)
    live = result["live"]
    assert live.summary_status == "ok", live
    assert live.counters["dropped_oversize_frame"] > 50  # one per tick of each robot (3 s at 64 ms: 2 x 47)
    import pandas as pd
    assert pd.read_csv(tmp_path / "live/robots.csv").frames_sent.min() > 40  # the small frames went out


def listening_ports(pid: int) -> list[str]:
    out = subprocess.run(["ss", "-ltnpH"], capture_output=True, text=True).stdout
    return [line for line in out.splitlines() if f"pid={pid}," in line]


@pytest.mark.skipif(subprocess.run(["which", "ss"], capture_output=True).returncode != 0, reason="needs ss")
def test_agents_listen_nowhere_and_another_peer_cannot_forge_their_observations(tmp_path):
    """A forging peer joins the session (listening itself, so gossip would have connected the agents to it)
    and publishes observations with future ticks on robot 0's key: they never reach the agent, whose run is
    byte for byte the in-process one."""
    import zenoh

    from agents.api import Observation
    from agents.runtime import zenoh_config
    from agents.wire import encode_observation
    spec = spec_file(tmp_path, duration=20.0, robots=2)
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet"]) == 0
    port, session = free_port(), "forge" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port)
    agents = [agent_process(r, session, port) for r in range(2)]
    forger = zenoh.open(zenoh_config(listen=f"tcp/127.0.0.1:{free_port()}", connect=f"tcp/127.0.0.1:{port}"))
    try:
        fake = encode_observation(0, Observation(t_s=999.0, tick=10_000, proximity=(0.0,) * 8, floor=(0.0,) * 3,
                                                 wheel_steps=(0, 0)))
        deadline = time.monotonic() + 120
        while thread.is_alive() and time.monotonic() < deadline:
            forger.put(f"tb/{session}/robot/0/obs", fake)
            for a in agents:
                assert listening_ports(a.pid) == [], listening_ports(a.pid)
            time.sleep(0.05)
        thread.join(timeout=5)
    finally:
        forger.close()
        stop(agents)
    live = result["live"]
    assert live.summary_status == "ok" and live.counters.get("late", 0) == 0, live
    assert digest(tmp_path / "live") == digest(tmp_path / "inproc")


def test_one_agent_per_robot_a_second_and_a_replacement_are_refused(tmp_path):
    """Rejoin policy: the first agent to declare a token for a robot drives it; a second one is refused
    (one line, exit 2) and the run is untouched; once a robot's agent is lost the robot stays stopped and a
    replacement is refused too."""
    spec = spec_file(tmp_path, duration=600.0, robots=2)  # about 10 s of wall time in lockstep
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet"]) == 0
    port, session = free_port(), "dup" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port, deadline_s=2.0)
    agents = [agent_process(r, session, port) for r in range(2)]
    time.sleep(1.0)
    duplicate = subprocess.run([sys.executable, "-m", "agents", "beacon", "--robot", "0", "--session", session,
                                "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT, capture_output=True, text=True,
                               timeout=60)
    try:
        assert duplicate.returncode == 2, duplicate
        assert duplicate.stderr.strip().startswith("error: refused: robot 0 is running"), duplicate.stderr
        assert len(duplicate.stderr.strip().splitlines()) == 1
        # a peer that skips the info and declares a token for robot 0 anyway is refused by the emulator, and
        # its token going away is not robot 0's agent going away
        import zenoh

        from agents.runtime import zenoh_config
        rogue = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
        seen = []
        events = rogue.declare_subscriber(f"tb/{session}/events", lambda s: seen.append(json.loads(
            s.payload.to_bytes())))
        token = rogue.liveliness().declare_token(f"tb/{session}/agent/0/rogue123")
        deadline = time.monotonic() + 10
        while not any(e.get("instance") == "rogue123" for e in seen) and time.monotonic() < deadline:
            time.sleep(0.05)
        token.undeclare()
        del events
        rogue.close()
        assert {"v": 2, "event": "agent_refused", "robot": 0, "instance": "rogue123", "reason": "duplicate"} in seen
        thread.join(timeout=300)
    finally:
        stop(agents)
    assert result["live"].summary_status == "ok" and result["live"].counters.get("refused_duplicate") == 1
    assert digest(tmp_path / "live") == digest(tmp_path / "inproc")
    events = json.loads((tmp_path / "live/live_events.json").read_text())
    assert [e["event"] for e in events["events"]].count("agent_refused") == 1

    session = "lost" + os.urandom(4).hex()
    port = free_port()
    thread, result = start_external(tmp_path, spec, session, port, name="lost", deadline_s=2.0)
    agents = [agent_process(r, session, port) for r in range(2)]
    try:
        deadline = time.monotonic() + 60
        while not (tmp_path / "lost").exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(2.0)
        agents[1].kill()
        agents[1].wait()
        time.sleep(1.0)
        replacement = subprocess.run([sys.executable, "-m", "agents", "beacon", "--robot", "1", "--session", session,
                                      "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT, capture_output=True,
                                     text=True, timeout=60)
        thread.join(timeout=300)
    finally:
        stop(agents)
    assert replacement.returncode == 2 and replacement.stderr.startswith("error: refused: robot 1 is lost"), \
        replacement
    assert result["live"].summary_status == "agent_lost" and result["live"].lost == [1]


def test_the_manifest_and_events_say_what_drove_the_robots(tmp_path):
    spec = spec_file(tmp_path, duration=2.0, robots=2)
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet"]) == 0
    assert main(["live", str(spec), "--out", str(tmp_path / "live"), "--listen", f"tcp/127.0.0.1:{free_port()}"]) == 0
    assert json.loads((tmp_path / "inproc/manifest.json").read_text())["transport"] == {"kind": "in_process"}
    transport = json.loads((tmp_path / "live/manifest.json").read_text())["transport"]
    assert transport["kind"] == "live" and transport["agents"] == "spawn" and transport["mode"] == "lockstep"
    events = json.loads((tmp_path / "live/live_events.json").read_text())
    assert sorted(events["agents"]) == ["0", "1"]
    for agent in events["agents"].values():
        assert agent["controller"] == "beacon" and agent["version"].startswith("testbed ") and agent["instance"]
    assert events["events"][-1]["event"] == "run_end" and events["events"][-1]["status"] == "ok"
    assert digest(tmp_path / "live") == digest(tmp_path / "inproc")  # the tables do not say how they ran


def test_no_secret_reaches_stdout(tmp_path):
    spec = spec_file(tmp_path, duration=2.0, robots=1)
    done = subprocess.run([sys.executable, "-m", "runs.cli", "live", str(spec), "--out", str(tmp_path / "x"),
                           "--agents", "external", "--startup-timeout-s", "2", "--user", "lab", "--password",
                           "s3cret-Pw", "--listen", f"tcp/127.0.0.1:{free_port()}"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert "agent" in done.stdout and "TESTBED_ZENOH_PASSWORD" in done.stdout
    assert "s3cret-Pw" not in done.stdout + done.stderr
    for log in (tmp_path / "x").rglob("*"):
        if log.is_file():
            assert b"s3cret-Pw" not in log.read_bytes(), log


def test_every_observation_field_round_trips_exactly_images_included():
    """Neighbours (a sensing chain), a laser scan, fiducials (and a failed fiducial camera), and a camera image
    as the raw attachment: the remote controller sees what the in-process one sees."""
    import numpy as np

    from agents.api import Observation
    from agents.wire import encode_observation, image_attachment

    image = np.random.default_rng(1).integers(0, 256, (48, 64, 3), dtype=np.uint8)
    for fiducials in (((3, 1.25, -0.5, 0.1),), None):
        obs = Observation(t_s=1.5, tick=3, proximity=(0.1,), floor=(), wheel_steps=(1, 2),
                          neighbours=((-1, 0.05, 0.3), (2, 0.08, -1e-9)), laser=(0.5, 8.0, 1 / 3), fiducials=fiducials,
                          camera=image, camera_pan_rad=1 / 3)
        robot, back = decode_observation(encode_observation(4, obs), image_attachment(obs))
        assert robot == 4 and np.array_equal(back.camera, image)
        assert (back.neighbours, back.laser, back.fiducials) == (obs.neighbours, obs.laser, obs.fiducials)
        assert back.camera_pan_rad == obs.camera_pan_rad
    with pytest.raises(WireError, match="camera"):
        decode_observation(encode_observation(4, obs), image_attachment(obs)[:-1])
