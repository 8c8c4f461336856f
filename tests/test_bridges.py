"""The e-puck2 bridge against a faithful implementation of the robot's Wi-Fi TCP protocol."""

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

from agents.api import Action
from agents.bridges.base import BridgeHub, run_bridge
from agents.bridges.epuck2 import Epuck2, command_packet, parse_sensors
from testbed.platforms import EPUCK
from tests.fake_epuck2 import FakeEpuck2

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_packets_follow_the_documented_layout():
    packet = command_packet(-300, 1200, 0x02, 0b100001)
    assert len(packet) == 21 and packet[0] == 0x80 and packet[1] == 0x02
    assert packet[3:5] == (-300).to_bytes(2, "little", signed=True) and packet[5:7] == (1200).to_bytes(2, "little")
    assert packet[7] == 0b100001
    fake = FakeEpuck2(start_steps=(-5, 40000))
    fake.proximity = list(range(100, 900, 100))
    proximity, ground, steps, battery = parse_sensors(fake.sensor_block())
    assert proximity == fake.proximity and ground == [900, 900, 900] and battery == 3900
    assert steps == (-5, 40000 - 65536)  # int16 on the wire
    fake.close()


def test_bridge_unwraps_steps_and_converts_speeds():
    fake = FakeEpuck2(start_steps=(32700, -32700))
    robot = Epuck2("127.0.0.1", fake.port)
    try:
        robot.write(Action(wheels=(2 * 3.141592653589793, -100.0)))  # 1000 steps/s; clipped to -1200
        robot.read()
        time.sleep(0.3)
        _, _, steps = robot.read()
        assert fake.commands[-1][:2] == (1000, -1200)
        assert 200 < steps[0] < 400 and -450 < steps[1] < -250  # across the int16 wrap, no jump
    finally:
        robot.close()
        fake.close()


def test_testbed_agent_drives_the_robot_through_the_bridge_unchanged():
    fake = FakeEpuck2()
    robot = Epuck2("127.0.0.1", fake.port)
    port = free_port()
    hub = BridgeHub(0, "avoid", {}, EPUCK.spec, f"tcp/127.0.0.1:{port}")
    stop = threading.Event()
    thread = threading.Thread(target=run_bridge, args=(hub, robot.read, robot.write), kwargs={"stop": stop})
    thread.start()
    agent = subprocess.Popen([sys.executable, "-m", "runs.cli", "agent", "avoid", "--robot", "0", "--session",
                              hub.session_id, "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not any(c[0] > 0 for c in fake.commands):
            time.sleep(0.05)
        cruise = [c for c in fake.commands if c[0] > 0]
        assert cruise and cruise[-1][:2] == (800, 800)  # the avoid agent's cruise: 0.8 x 1000 steps/s
        fake.proximity[0] = fake.proximity[7] = 2000  # an obstacle right ahead
        while time.monotonic() < deadline and not any(c[0] < 0 and c[1] < 0 for c in fake.commands):
            time.sleep(0.05)
        assert any(c[0] < 0 and c[1] < 0 for c in fake.commands)  # it backs off
        assert hub.counters["actions"] >= 2  # at least the cruise and the back-off
    finally:
        stop.set()
        thread.join(timeout=10)
        hub.close()  # the bridge's token goes: the agent exits
        agent.wait(timeout=20)
        robot.close()
        fake.close()
    assert fake.commands[-1][:2] == (0, 0)  # stopped when the bridge ends
    assert agent.returncode == 0  # the agent exits when the bridge's token goes


def test_testbed_agent_drives_a_thymio_through_the_tdm_unchanged():
    from agents.bridges.thymio import run_thymio_bridge, wheel_target
    from testbed.platforms import THYMIO_II
    from tests.fake_thymio import FakeThymio

    assert wheel_target(2 * 0.2 / 0.022) == 500 and wheel_target(-1.0) == -55
    fake = FakeThymio()
    port = free_port()
    hub = BridgeHub(0, "avoid", {}, THYMIO_II.spec, f"tcp/127.0.0.1:{port}")
    stop = threading.Event()
    ticks = {}
    thread = threading.Thread(target=lambda: ticks.setdefault(
        "n", run_thymio_bridge(hub, "127.0.0.1", fake.port, stop=stop)))
    thread.start()
    agent = subprocess.Popen([sys.executable, "-m", "agents", "avoid", "--robot", "0", "--session", hub.session_id,
                              "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    try:
        cruise = wheel_target(0.8 * THYMIO_II.spec.max_wheel_speed_rad_s)
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (cruise, cruise) not in fake.targets:
            time.sleep(0.05)
        assert (cruise, cruise) in fake.targets  # the avoid agent's cruise reached the motors
        fake.node.variables["prox.horizontal"] = [0, 0, 4000, 0, 0, 0, 0]  # obstacle straight ahead
        while time.monotonic() < deadline and not any(a < 0 and b < 0 for a, b in fake.targets):
            time.sleep(0.05)
        assert any(a < 0 and b < 0 for a, b in fake.targets)  # it backs off
    finally:
        stop.set()
        thread.join(timeout=20)
        hub.close()
        agent.wait(timeout=20)
        fake.close()
    # a tick for the cruise and one for the backing off at least (an agent that answers at once needs no
    # more: 5 ticks in one CI run, where "> 5" had assumed a slower one), then the stop reached the motors
    assert ticks["n"] >= 2 and fake.targets[-1] == (0, 0)


def test_a_bridge_to_a_closed_port_is_one_line_and_exit_2(capsys):
    """Nothing listens on the port: one error line naming the robot and the address, no agent command on
    stdout (it used to print one, then a traceback)."""
    from runs.cli import main

    port = free_port()
    for kind, robot in (("thymio", "Thymio Device Manager"), ("epuck2", "e-puck2")):
        code = main(["bridge", kind, "--host", "127.0.0.1", "--port", str(port), "--robot", "0",
                     "--listen", f"tcp/127.0.0.1:{free_port()}"])
        out, err = capsys.readouterr()
        assert code == 2 and out == "", out
        assert err.startswith(f"error: --host: cannot reach the {robot} at 127.0.0.1:{port}"), err
        assert len(err.strip().splitlines()) == 1
