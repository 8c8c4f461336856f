"""Live mode over real zenoh sessions on loopback: lockstep equivalence, lost agents, fuzzing."""

import contextlib
import hashlib
import json
import os
import random
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from agents.api import Action, Observation, RxFrame, TxFrame
from agents.wire import WireError, decode_action, decode_observation, encode_action, encode_observation
from runs.cli import main
from runs.live import run_live
from runs.scenarios import expand
from runs.spec import load_experiment

ROOT = Path(__file__).resolve().parents[1]

BEACONS = """
scenario = "avoid"
seed = 5
duration_s = {duration}
[params]
robots = {robots}
controller = "beacon"
beacon_period_s = 0.5
[params.radio]
[record]
trajectories = true
"""


PATIENT_START_S = 120.0
"""How long a test's agents wait for the emulator (30 s by default): a loaded machine's emulator can take
longer to start, and the tests' own limits are 120 s."""
PATIENT_DEADLINE_S = 30.0
"""The lockstep wait for an action in tests that compare a live run's bytes with the in-process run's: the
default 2 s is a deadline a loaded CI machine can miss (a late tick reuses the last action, and the bytes
differ), and those tests are not about lateness. Tests of lost agents keep 2 s."""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def digest(folder: Path, names=("runs.csv", "robots.csv", "trajectories/0000.csv.gz")) -> dict:
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in names}


def spec_file(tmp_path, duration=8.0, robots=4):
    path = tmp_path / "beacons.toml"
    path.write_text(BEACONS.format(duration=duration, robots=robots))
    return path


def test_wire_round_trip_is_exact():
    obs = Observation(t_s=0.1 + 0.2, tick=7, proximity=(67.19, 1e-300, 4095.0), floor=(1000.0,),
                      wheel_steps=(-3, 12), rx=(RxFrame(b"\x00\xff", 3, -61.0, 0.25),))
    robot, back = decode_observation(encode_observation(2, obs))
    assert robot == 2 and back == obs
    action = Action(wheels=(1.5, -2.25), tx=(TxFrame(b"ab", 5),), leds=(1, 0))
    assert decode_action(encode_action(2, 7, action)) == (2, 7, action)
    for bad in (b"", b"{", b'{"v": 2}', b"[1]", json.dumps({"v": 1, "robot": 1, "tick": 1, "wheels": [1]}).encode(),
                json.dumps({"v": 1, "robot": "1", "tick": 1, "wheels": [1, 2]}).encode(), b"x" * 70000):
        with pytest.raises(WireError):
            decode_action(bad)


def test_lockstep_with_spawned_agents_equals_the_in_process_run(tmp_path):
    spec = spec_file(tmp_path)
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet"]) == 0
    assert main(["live", str(spec), "--out", str(tmp_path / "live"), "--listen",
                 f"tcp/127.0.0.1:{free_port()}", "--deadline-s", str(PATIENT_DEADLINE_S)]) == 0
    assert digest(tmp_path / "live") == digest(tmp_path / "inproc")
    events = json.loads((tmp_path / "live/live_events.json").read_text())
    assert events["lost_robots"] == [] and events["counters"].get("late", 0) == 0
    assert len(events["session"]) == 16  # not guessable: 64 random bits


def start_external(tmp_path, spec, session, port, name="live", **kwargs):
    """An emulator for external agents in a thread, writing tmp_path/name; its LiveResult lands in result."""
    kwargs.setdefault("deadline_s", PATIENT_DEADLINE_S)
    experiment = load_experiment(spec)
    run = expand(experiment)[0]
    result = {}

    def emulator():
        result["live"] = run_live(run, tmp_path / name, f"tcp/127.0.0.1:{port}", agents="external",
                                  spec=experiment, session_id=session, **kwargs)
    thread = threading.Thread(target=emulator, daemon=True)
    thread.start()
    return thread, result


def stop(processes) -> None:
    for p in processes:
        p.kill()
        p.wait()


class ClockWatch:
    """Follows the emulator's tb/S/clock, so a test acts at a simulated time, not a wall-clock guess."""

    def __init__(self, session, port):
        import zenoh

        from agents.runtime import zenoh_config
        self.t_s = -1.0
        self.z = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
        self.sub = self.z.declare_subscriber(f"tb/{session}/clock", self._tick)

    def _tick(self, sample):
        self.t_s = max(self.t_s, json.loads(sample.payload.to_bytes())["t_s"])

    def wait_for(self, t_s, timeout_s=120):
        deadline = time.monotonic() + timeout_s
        while self.t_s < t_s and time.monotonic() < deadline:
            time.sleep(0.01)
        assert self.t_s >= t_s, f"simulation did not reach {t_s} s"

    def close(self):
        del self.sub
        self.z.close()


def agent_process(robot, session, port):
    return subprocess.Popen([sys.executable, "-m", "agents", "beacon", "--robot", str(robot), "--session", session,
                             "--connect", f"tcp/127.0.0.1:{port}", "--timeout-s", str(PATIENT_START_S)], cwd=ROOT,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)


def test_killing_an_agent_mid_run_stops_that_robot_and_the_run_goes_on(tmp_path):
    spec = spec_file(tmp_path, duration=60.0, robots=3)
    port, session = free_port(), "killtest" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port, deadline_s=2.0)
    agents = [agent_process(r, session, port) for r in range(3)]
    clock = ClockWatch(session, port)
    try:
        progress = tmp_path / "live"
        clock.wait_for(10.0)
        agents[1].kill()
        thread.join(timeout=300)
        assert not thread.is_alive()
    finally:
        clock.close()
        stop(agents)
    live = result["live"]
    assert live.summary_status == "agent_lost" and live.lost == [1]
    lost = [e for e in json.loads((tmp_path / "live/live_events.json").read_text())["events"]
            if e["event"] == "agent_lost"]
    assert len(lost) == 1 and lost[0]["t_s"] >= 10.0 and lost[0]["tick"] >= 10.0 / 0.064 - 2  # when it went
    import pandas as pd
    runs = pd.read_csv(progress / "runs.csv")
    assert list(runs.status) == ["agent_lost"] and runs.sim_time_s.iloc[0] == 60.0
    traj = pd.read_csv(progress / "trajectories/0000.csv.gz")
    last = traj[(traj.robot == 1) & (traj.t_s > 50)]
    assert last.x_m.max() - last.x_m.min() < 1e-6  # stopped for good
    moving = traj[(traj.robot == 0) & (traj.t_s > 50)]
    assert moving.x_m.max() - moving.x_m.min() > 0.1


def test_fuzzed_actions_are_dropped_and_counted_never_a_crash(tmp_path):
    # long enough to outlast the fuzzing (10,000 messages take about a second), which starts at t = 1 s
    spec = spec_file(tmp_path, duration=400.0, robots=2)
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet"]) == 0
    port, session = free_port(), "fuzz" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port)
    agents = [agent_process(r, session, port) for r in range(2)]
    import zenoh

    from agents.runtime import zenoh_config
    rng = random.Random(1)
    sent = 0
    z = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
    clock = ClockWatch(session, port)
    try:
        # BLOCK: on a loaded machine zenoh's default (drop what the link cannot take now) lost 10-25 % of the
        # messages before they left this process, and the test counts what the emulator received
        pubs = {r: z.declare_publisher(f"tb/{session}/robot/{r}/act", congestion_control=zenoh.CongestionControl.BLOCK)
                for r in (0, 1, 7)}
        clock.wait_for(1.0)
        deadline = time.monotonic() + 30  # zenoh sends nothing until the emulator's subscription is known here
        while not all(p.matching_status.matching for p in pubs.values()) and time.monotonic() < deadline:
            time.sleep(0.01)
        valid = json.loads(encode_action(0, 0, Action()).decode())
        while sent < 10_000:
            kind = sent % 6
            if kind == 5:
                payload = b"[" * 5000  # deeper than the JSON parser's recursion limit
            elif kind == 0:
                payload = bytes(rng.getrandbits(8) for _ in range(rng.randint(0, 64)))
            elif kind == 1:
                payload = json.dumps({**valid, "tick": -1 - rng.randint(0, 10**6)}).encode()  # stale tick
            elif kind == 2:
                payload = json.dumps({**valid, "robot": 1}).encode()  # names robot 1, sent on robot 0's key
            elif kind == 3:
                payload = b"{" * 70_000  # oversize
            else:
                payload = json.dumps({**valid, "wheels": ["fast", None]}).encode()
            pubs[rng.choice((0, 1, 7))].put(payload)
            sent += 1
        fuzzed_until = clock.t_s
        thread.join(timeout=300)
        assert not thread.is_alive()
    finally:
        clock.close()
        z.close()
        stop(agents)
    live = result["live"]
    assert fuzzed_until < 400.0  # the run was still going when the last message went out
    assert live.summary_status == "ok" and live.lost == []
    assert sum(v for k, v in live.counters.items() if k.startswith("dropped_")) >= 9_000, live.counters
    assert digest(tmp_path / "live") == digest(tmp_path / "inproc")  # the run itself was untouched


def test_readme_steps_for_external_agents(tmp_path):
    """The README's recipe: start the emulator with --agents external, then each printed command."""
    spec = spec_file(tmp_path, duration=5.0, robots=10)
    port = free_port()
    emulator = subprocess.Popen([sys.executable, "-m", "runs.cli", "live", str(spec), "--out", str(tmp_path / "ext"),
                                 "--agents", "external", "--listen", f"tcp/127.0.0.1:{port}"], cwd=ROOT,
                                stdout=subprocess.PIPE, text=True)
    agents = []
    try:
        lines = []

        def printed(line: str) -> bool:
            return line.split()[1:2] == ["agent"] and line.split()[0].endswith("testbed")
        while len([line for line in lines if printed(line)]) < 10:
            lines.append(emulator.stdout.readline())
        for line in lines:
            if printed(line):
                words = line.split()
                assert Path(words[0]).is_file()  # a full path to the console script, ready to paste
                agents.append(subprocess.Popen([sys.executable, "-m", "agents", *words[2:]], cwd=ROOT,
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        out, _ = emulator.communicate(timeout=120)
    finally:
        emulator.kill()
        stop(agents)
    assert emulator.returncode == 0 and "status=ok" in out
    assert (tmp_path / "ext/runs.csv").exists()


def test_realtime_mode_paces_and_applies_actions_as_they_arrive(tmp_path):
    spec = spec_file(tmp_path, duration=3.0, robots=2)
    assert main(["live", str(spec), "--out", str(tmp_path / "rt"), "--mode", "realtime", "--factor", "3",
                 "--listen", f"tcp/127.0.0.1:{free_port()}"]) == 0
    import pandas as pd
    robots = pd.read_csv(tmp_path / "rt/robots.csv")
    assert (robots.distance_m > 0.1).all()  # the agents' actions drove the robots
    events = json.loads((tmp_path / "rt/live_events.json").read_text())
    ticks = 2 * 3.0 / 0.064
    assert events["counters"].get("no_new_action", 0) < ticks / 2


def test_password_protected_session(tmp_path):
    spec = spec_file(tmp_path, duration=2.0, robots=2)
    port = free_port()
    # spawned agents get the credentials: the run completes
    assert main(["live", str(spec), "--out", str(tmp_path / "ok"), "--user", "lab", "--password", "pw",
                 "--listen", f"tcp/127.0.0.1:{port}"]) == 0
    # an agent with the wrong password never connects
    session = "auth" + os.urandom(4).hex()
    thread, result = start_external(tmp_path, spec, session, port, startup_timeout_s=4.0, user="lab", password="pw")
    intruder = subprocess.Popen([sys.executable, "-m", "agents", "beacon", "--robot", "0", "--session", session,
                                 "--connect", f"tcp/127.0.0.1:{port}", "--user", "lab", "--password", "nope",
                                 "--timeout-s", "3"], cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    thread.join(timeout=60)
    intruder.wait(timeout=30)
    assert result["live"].summary_status == "error" and intruder.returncode == 2


def test_live_lamp_publishes_tracker_frames_on_zenoh_and_swistrack(tmp_path):
    """A short live lamp run: frames on tb/S/tracker and SwisTrack TCP; the run itself as in-process.

    The emulator waits for external agents, so the test subscribes and connects first, then starts them."""
    import zenoh

    from agents.runtime import zenoh_config
    from tracker.swistrack import parse
    spec = ROOT / "runs/experiments/lamp_small.toml"
    sets = ["params.random_phase_s=3", "params.phase_timeout_s=4"]
    assert main(["run", str(spec), "--out", str(tmp_path / "inproc"), "--quiet", "--runs", "1",
                 *(x for item in sets for x in ("--set", item))]) == 0
    port, track_port, session = free_port(), free_port(), "lamp" + os.urandom(4).hex()
    experiment = load_experiment(spec, sets)
    thread = threading.Thread(daemon=True, target=lambda: run_live(
        expand(experiment)[0], tmp_path / "live", f"tcp/127.0.0.1:{port}", agents="external", spec=experiment,
        session_id=session, swistrack_port=track_port))
    thread.start()
    frames, data = [], []
    z = zenoh.open(zenoh_config(connect=f"tcp/127.0.0.1:{port}"))
    agents = []
    try:
        sub = z.declare_subscriber(f"tb/{session}/tracker", lambda s: frames.append(json.loads(s.payload.to_bytes())))
        deadline = time.monotonic() + 30
        while True:
            try:
                client = socket.create_connection(("127.0.0.1", track_port), timeout=2)
                break
            except OSError:
                assert time.monotonic() < deadline
                time.sleep(0.1)
        client.settimeout(1.0)
        time.sleep(0.5)  # let the subscription and the TCP client settle before the run starts
        agents = [subprocess.Popen([sys.executable, "-m", "agents", "lamp", "--robot", str(r), "--session", session,
                                    "--connect", f"tcp/127.0.0.1:{port}"], cwd=ROOT, stdout=subprocess.DEVNULL,
                                   stderr=subprocess.DEVNULL) for r in range(10)]
        while thread.is_alive() and time.monotonic() < deadline + 240:
            with contextlib.suppress(TimeoutError):
                data.append(client.recv(65536))
        client.close()
        del sub
    finally:
        z.close()
        stop(agents)
    assert not thread.is_alive()
    assert frames and {"t_s", "frame", "tracks"} <= set(frames[0]) and len(frames[-1]["tracks"]) >= 9
    lines = b"".join(data).split(b"\r\n")
    commands = [parse(line)[0] for line in lines if line.startswith(b"$")]
    assert commands.count("STEP_START") >= 10 and "PARTICLE" in commands
    a = (tmp_path / "live/runs.csv").read_text().splitlines()
    b = (tmp_path / "inproc/runs.csv").read_text().splitlines()
    assert a == b[:2]


def test_a_live_run_whose_agents_never_connect_is_a_one_line_error_and_exit_2(tmp_path):
    spec = spec_file(tmp_path, duration=5.0, robots=2)
    done = subprocess.run([sys.executable, "-m", "runs.cli", "live", str(spec), "--out", str(tmp_path / "none"),
                           "--agents", "external", "--startup-timeout-s", "2", "--listen",
                           f"tcp/127.0.0.1:{free_port()}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and "did not connect within 2.0 s" in err[0], done.stderr


def test_zenoh_refusals_are_one_line_errors_and_exit_2(tmp_path):
    spec = spec_file(tmp_path, duration=5.0, robots=2)
    taken = socket.socket()
    taken.bind(("127.0.0.1", 0))
    taken.listen()
    try:
        cases = [(["live", str(spec), "--out", str(tmp_path / "a"), "--listen",
                   f"tcp/127.0.0.1:{taken.getsockname()[1]}"], "Address already in use"),
                 (["live", str(spec), "--out", str(tmp_path / "b"), "--listen", "tcp/127.0.0.1:99999"],
                  "invalid port"),
                 (["agent", "avoid", "--robot", "0", "--session", "s", "--connect", "bogus"], "--connect bogus")]
        for args, expected in cases:
            done = subprocess.run([sys.executable, "-m", "runs.cli", *args], cwd=ROOT, capture_output=True,
                                  text=True, timeout=60)
            err = done.stderr.strip().splitlines()
            assert done.returncode == 2 and len(err) == 1 and expected in err[0], done.stderr
            assert "Traceback" not in done.stderr and ".rs:" not in done.stderr
    finally:
        taken.close()
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()
